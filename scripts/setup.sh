#!/usr/bin/env bash
# The one set-up command for a fresh Debian/Ubuntu machine with Python 3.11 (see README.md):
# system packages, a .venv at the repo root, and every pinned Python dependency from pyproject.toml.
# Safe to run again: an existing .venv is reused and pip only installs what is missing.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
say() { printf '[setup] %s\n' "$*"; }

# System packages: open3d needs libusb-1.0; the emulated sites (palpation sites) need ip and sysctl;
# tests/test_operator.py drives the keyboard operator through tmux; tests/test_view.py opens the
# browser view in headless chromium; the libfaketime wheel is built from source (gcc, make).
SYSTEM_PACKAGES=(libusb-1.0-0 iproute2 procps tmux chromium gcc make libc6-dev)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
missing=()
for pkg in "${SYSTEM_PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done
if [ "${#missing[@]}" -gt 0 ]; then
    say "apt-get update"
    $SUDO apt-get update
    say "apt-get install -y ${missing[*]}"
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
else
    say "system packages already installed: ${SYSTEM_PACKAGES[*]}"
fi

# Python 3.11: the pinned wheels (torch, pin, the ROS 2 wheels) are built for it.
PYTHON=""
for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1 &&
        "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
        PYTHON="$candidate"
        break
    fi
done
if [ -z "$PYTHON" ]; then
    echo "[setup] error: Python 3.11 not found (tried python3.11, python3)" >&2
    exit 1
fi

if [ -x .venv/bin/python ] && .venv/bin/python -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    say "reusing .venv ($(.venv/bin/python --version))"
else
    if [ -e .venv ]; then
        echo "[setup] error: .venv exists but is not a Python 3.11 venv; remove it and run again" >&2
        exit 1
    fi
    say "creating .venv with $PYTHON ($("$PYTHON" --version))"
    "$PYTHON" -m venv .venv
fi

say "upgrading pip"
.venv/bin/python -m pip install --upgrade pip
say "pip install -e '.[dev]'"
.venv/bin/python -m pip install -e '.[dev]'
say "done: .venv/bin/palpation --help; tests: .venv/bin/python -m pytest -q tests"
