"""Reading node logs: the last lines of a log file, and the ``totals:`` line a node writes at shutdown.

A node's totals line (``palpation_ros/ros/diagnostics.py``, ``Diagnostics.summary``) reads::

    [INFO] [1765000000.123456789] [follower_arm]: totals: published /follower/joint_states=10001,
    received leader_joint_states=9990, ticks=20002 skipped=0
"""
from __future__ import annotations

import re
from collections import deque
from pathlib import Path

TOTALS = "totals: "
_PAIR = re.compile(r"(published|received)\s+(\S+?)=(\d+)")
_TICKS = re.compile(r"ticks=(\d+)\s+skipped=(\d+)")


def tail(path: str | Path, lines: int = 15) -> list[str]:
    """The last ``lines`` lines of a text file ([] if it does not exist)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, "r", errors="replace") as f:
        return [line.rstrip("\n") for line in deque(f, maxlen=lines)]


def totals_line(path: str | Path, node: str | None = None) -> str | None:
    """The last ``totals:`` line of a log file, from ``totals:`` on (None if the node wrote none);
    ``node``: that node's (a process of several nodes writes one each)."""
    path = Path(path)
    if not path.is_file():
        return None
    found = None
    marker = TOTALS if node is None else f"[{node}]: {TOTALS}"
    with open(path, "r", errors="replace") as f:
        for line in f:
            at = line.find(marker)
            if at >= 0:
                found = line[line.find(TOTALS, at):].rstrip("\n")
    return found


def node_log(log_dir: str | Path, node: str) -> Path | None:
    """The log holding ``node``'s lines: its own ``<node>.log``, or its site's when the launcher composed
    it with others (the default); None if no log of ``log_dir`` names it."""
    own = Path(log_dir) / f"{node}.log"
    if own.is_file():
        return own
    marker = f"[{node}]:"
    return next((log for log in sorted(Path(log_dir).glob("*.log")) if marker in log.read_text(errors="replace")), None)


def find_totals_line(log_dir: str | Path, node: str) -> str | None:
    """``node``'s ``totals:`` line in whichever log of ``log_dir`` holds it: its own, or its site's
    when the launcher composed it with others (the default)."""
    return next((line for log in sorted(Path(log_dir).glob("*.log")) if (line := totals_line(log, node))), None)


def parse_totals(line: str) -> dict:
    """``{"published": {topic: n}, "received": {input: n}, "ticks": n|None, "skipped": n|None}``."""
    out = {"published": {}, "received": {}, "ticks": None, "skipped": None}
    for kind, name, count in _PAIR.findall(line):
        out[kind][name] = int(count)
    ticks = _TICKS.search(line)
    if ticks:
        out["ticks"], out["skipped"] = int(ticks.group(1)), int(ticks.group(2))
    return out
