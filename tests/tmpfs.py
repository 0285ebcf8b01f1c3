"""A small tmpfs of its own for a test that fills a disk (a full disk the test can make at will)."""
import contextlib
import os
import subprocess
from pathlib import Path

import pytest


@contextlib.contextmanager
def small_disk(where: Path, size: str):
    """``where`` (created) as a tmpfs of ``size`` (mount's ``size=``, e.g. ``2m``) for the ``with``
    block, unmounted after; the test is skipped if this process may not mount (not root)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs to fill needs root (mount -t tmpfs)")
    where.mkdir(parents=True, exist_ok=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], check=True)
    try:
        yield where
    finally:
        subprocess.run(["umount", "--lazy", str(where)], check=True)
