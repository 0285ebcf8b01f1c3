"""A process's end without Python's teardown (the nodes', a composed process's and ``palpation launch``'s)."""
from __future__ import annotations

import os
import sys


def exit_without_teardown(code: int = 0) -> None:
    """End the process now that it has closed what it wrote and shut its ROS context down.

    Used at the end of every node and of ``palpation launch``. Python's teardown of the modules they
    import (open3d 0.2 s, torch 0.7 s, rclpy 0.15 s on these machines) would otherwise follow every
    stop, and the launcher stops the nodes one after another: with six nodes that was most of the 2 s
    a launch may take to exit after a node died. Nothing is lost: the bag, the log files and the DDS
    participant are closed by then; only the standard streams need flushing.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
