"""A node process held before it joins the graph until the launcher lets it (plain Python, no rclpy).

``palpation launch`` spawns every process of a run at once and each one imports its modules (open3d,
numba, pinocchio, PyBullet: 1-5 s a process on these VMs) meanwhile, while the graph still starts in
its order: a process joins it (rclpy.init, its nodes built) only once the launcher writes to the pipe
whose read end it was handed in ``PALPATION_START_GATE_FD``. End of file instead (the launcher
stopped before this process's turn, or died) ends the process before it touched DDS.
"""
from __future__ import annotations

import os

GATE_FD_ENV = "PALPATION_START_GATE_FD"


def wait_for_turn() -> bool:
    """Block until the launcher lets this process start (True); False if it never will (end of file).
    True at once when the process was not started with a gate (``palpation run``, ``ros2 run``)."""
    fd = os.environ.pop(GATE_FD_ENV, None)
    if fd is None:
        return True
    with os.fdopen(int(fd), "rb", buffering=0) as gate:
        return gate.read(1) != b""
