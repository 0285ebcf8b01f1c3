"""The nice value of this process's session as a whole (Linux's scheduler autogroups)."""
from __future__ import annotations

from pathlib import Path

AUTOGROUP = Path("/proc/self/autogroup")


def set_autogroup_nice(nice: int) -> None:
    """The nice value of this process's session as a whole (its autogroup), where the kernel has
    autogroups (``/proc/sys/kernel/sched_autogroup_enabled``). The scheduler shares the CPU between
    sessions first and by nice value only within one, so on a desktop a browser in the user's session
    weighs as much as the whole graph, whatever its threads' nice values: with the view open, the
    follower's p99 latency of the leader's states reached 191 ms. Called only by a session's leader
    (the launcher starts each node in a session of its own), so a shell's session is never changed,
    or by the launcher for the operator's node, which must keep the terminal's session, while it runs
    (``autogroup_nice`` gives the value to restore)."""
    if AUTOGROUP.exists():
        AUTOGROUP.write_text(str(nice))


def autogroup_nice() -> int | None:
    """This session's autogroup nice value (None where the kernel has no autogroups)."""
    if not AUTOGROUP.exists():
        return None
    return int(AUTOGROUP.read_text().split()[-1])  # "/autogroup-25 nice -10"
