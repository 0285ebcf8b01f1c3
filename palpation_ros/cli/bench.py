"""``palpation bench <target>``: measured speed, as a table or one JSON object.

Targets compare parts as shares of one run, because these machines are shared and noisy; the
figures are what this run measured, not targets.
"""
from __future__ import annotations

import json
import os
import time

HELP = "measure speed: 'sim' = the lockstep rig's real-time factor and per-part step times"
TARGETS = ("sim",)


def add_arguments(parser) -> None:
    parser.add_argument("target", choices=TARGETS, help="what to measure")
    parser.add_argument("--duration", type=float, default=40.0,
                        help="simulated seconds of a palpation demonstration to time (default 40)")
    parser.add_argument("--phantom", help="phantom name (default: the params file's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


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


def run(args) -> int:
    result = bench_sim(args.duration, args.phantom, args.seed)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"lockstep rig on {result['phantom']}, {result['simulated_s']:.0f} simulated s on CPU {result['cpu']}, "
          f"in contact {100 * result['contact_share']:.0f} % of the time")
    print(f"  real-time factor   {result['realtime_factor']:.2f}")
    print(f"  step               {result['step_us']:.1f} µs")
    for part, us in result["part_step_us"].items():
        print(f"    {part:<16} {us:.1f} µs")
    return 0
