"""A site's wall clock set off from the other's, as two computers' clocks are without chrony or PTP.

On one machine both emulated sites read the same clock, so the offset estimate of ``peer_clock.py``
and every latency corrected by it would pass untested: they find 0 whether or not they are right.
``offset_env`` runs a site's processes under libfaketime (the pinned ``libfaketime`` package, which
builds it without its sleep functions), which shifts what they read from the wall clock
(``CLOCK_REALTIME``: ROS stamps, Fast DDS's source timestamps, ``time.time()``) by a constant.
Their monotonic clock is left alone, so the loops' timing, Fast DDS's timers and the link
emulator's delays are those of the real machine.
"""
from __future__ import annotations

import math
from pathlib import Path


def libfaketime() -> Path:
    """The shared library the ``libfaketime`` package built at its install."""
    import libfaketime as package

    return Path(package.__file__).parent / "vendor" / "libfaketime" / "src" / "libfaketime.so.1"


def offset_env(env: dict[str, str], offset_ms: float) -> dict[str, str]:
    """``env`` for processes whose wall clock reads ``offset_ms`` ahead of this machine's (behind if
    negative); raises ValueError for an offset that is not a number or a library that is missing."""
    if not math.isfinite(offset_ms):
        raise ValueError(f"a clock offset must be a finite number of ms, got {offset_ms}")
    library = libfaketime()
    if not library.exists():
        raise ValueError(f"a site clock offset needs libfaketime's library, {library}, which is missing: "
                         "reinstall the package (scripts/setup.sh)")
    out = dict(env)
    out["LD_PRELOAD"] = ":".join(filter(None, (str(library), env.get("LD_PRELOAD"))))
    out["FAKETIME"] = f"{offset_ms / 1e3:+.6f}"  # seconds: "+0.250000"
    out["FAKETIME_DONT_FAKE_MONOTONIC"] = "1"
    return out
