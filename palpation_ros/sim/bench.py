"""``palpation bench sim``: the lockstep rig's speed on one core."""
from __future__ import annotations

import os
import time


def bench_sim(duration_s: float, phantom: str | None, seed: int) -> dict:
    """Time the full rig (demonstrator, wall, leader, follower with contact, tactile) at 1 kHz."""
    from palpation_ros.sim.rig import TeleopRig

    if duration_s <= 0:
        raise ValueError("--duration must be > 0 s")
    # One core, as the target is stated: the rig is single-threaded and must not borrow a second one.
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    rig = TeleopRig(phantom=phantom, seed=seed, program="palpation")
    try:
        start = time.perf_counter()
        recording = rig.run(duration_s)
        wall_s = time.perf_counter() - start
    finally:
        rig.close()
    steps = rig.tick
    arrays = recording.arrays()
    return {
        "realtime_factor": duration_s / wall_s,
        "simulated_s": duration_s,
        "wall_s": wall_s,
        "steps": steps,
        "step_us": wall_s / steps * 1e6,
        "part_step_us": {part: seconds / steps * 1e6 for part, seconds in rig.part_seconds.items()},
        "contact_share": float((arrays["indentation_m"] > 0).mean()),
        "phantom": rig.phantom.name,
        "cpu": core,
    }
