"""How much disk a launched scenario's bag takes, and a warning before the run when its disk has less.

The estimate is a bag's bytes per second of run, measured once per scenario on a recorded run
(``BAG_BYTES_PER_S``; docs/recording.md, "A full disk", says how), times the run's duration; a run
without a duration is checked for ``OPEN_RUN_S`` of recording. It is meant to catch a disk that cannot
hold the run at all, not to predict the size to the percent: a graph that sends fewer messages (a
loaded machine's skipped ticks, lower observer rates) makes a smaller bag.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from palpation_ros.bags.writer import size_text

# Bag bytes per second of run: messages a second at the graph's full rates x bytes a message in the bag.
# teleop: two 20 s runs' bags held 140 and 154 B a message after zstd (42 046 messages in 5.6 MiB, 42 317
# in 6.2 MiB, the recorder's start included), and the graph sends about 2930 a second (both joint
# states, the hand's and the wall's wrenches at 500 Hz; the poses, the contact and /tf of each arm at
# 125 Hz; the skin's three at 100 Hz): 2930 x 150 B = 0.44 MB/s. A scenario not measured takes
# teleop's, the largest graph (the others have no leader arm).
BAG_BYTES_PER_S = {"teleop": 440_000}
OPEN_RUN_S = 60.0  # a run without --duration: warn when the disk holds less than this much recording


def expected_bag_bytes(scenario: str, duration_s: float) -> int:
    """The bag of ``duration_s`` of ``scenario``, in bytes (``BAG_BYTES_PER_S``)."""
    return int(BAG_BYTES_PER_S.get(scenario, BAG_BYTES_PER_S["teleop"]) * duration_s)


def space_warning(bag: Path, scenario: str, duration_s: float | None) -> str | None:
    """One line saying that the disk of ``bag`` (to be created) cannot hold the run's bag, or None."""
    free = shutil.disk_usage(Path(bag).parent).free
    run_s = OPEN_RUN_S if duration_s is None else duration_s
    needed = expected_bag_bytes(scenario, run_s)
    if free >= needed:
        return None
    lasts_s = free / expected_bag_bytes(scenario, 1.0)
    what = f"a {run_s:g} s {scenario} bag" if duration_s is not None else f"{run_s:g} s of {scenario} recording"
    return (f"{what} takes about {size_text(needed)}, and {Path(bag).parent} has {size_text(free)} free: the "
            f"recording stops when it is full (after about {lasts_s:.0f} s of it), and the run with it")
