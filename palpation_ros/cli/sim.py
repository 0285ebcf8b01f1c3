"""``palpation sim``: run the lockstep teleoperation rig (scripted demonstrator, both arms, wall, skin)."""
from __future__ import annotations

import json

HELP = "run the in-process lockstep rig at 1 kHz and summarise the teleoperation"


def add_arguments(parser) -> None:
    parser.add_argument("--phantom", help="phantom name in config/phantoms/ (default: the params file's)")
    parser.add_argument("--program", choices=("palpation", "free_space", "press"), help="what the demonstrator does")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: the whole demonstration)")
    parser.add_argument("--seed", type=int, help="demonstrator and sensor-noise seed")
    parser.add_argument("--params-file", help="ROS 2 params file (default: config/teleop.yaml)")
    parser.add_argument("--gui", action="store_true",
                        help="open PyBullet's viewer on the follower and run in real time")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def summarise(recording) -> dict:
    """Tracking, wall and contact figures of a rig recording (metres, newtons)."""
    import numpy as np

    a = recording.arrays()
    error = np.linalg.norm(a["leader_position"] - a["follower_position"], axis=1)
    contact = np.linalg.norm(a["contact_wrench"][:, :3], axis=1)
    touching = a["indentation_m"] > 0
    return {
        "duration_s": float(a["time_s"][-1]) if len(a["time_s"]) else 0.0,
        "tracking_rms_m": float(np.sqrt(np.mean(error ** 2))),
        "tracking_max_m": float(error.max()),
        "wall_active_share": float(np.mean(a["wall_active"])),
        "contact_share": float(np.mean(touching)),
        "contact_force_max_n": float(contact.max()),
        "contact_force_mean_n": float(contact[touching].mean()) if touching.any() else 0.0,
        "indentation_max_m": float(a["indentation_m"].max()),
        "tactile_readings": int(len(a["tactile_time_s"])),
    }


def run(args) -> int:
    from palpation_ros.sim.rig import TeleopRig

    rig = TeleopRig(phantom=args.phantom, params_file=args.params_file, seed=args.seed, program=args.program,
                    gui=args.gui)
    try:
        recording = rig.run(args.duration, progress=not args.json, realtime=args.gui)
    finally:
        rig.close()
    summary = summarise(recording)
    if args.json:
        print(json.dumps(summary))
    else:
        width = max(len(k) for k in summary)
        for key, value in summary.items():
            print(f"{key:<{width}}  {value:.4g}" if isinstance(value, float) else f"{key:<{width}}  {value}")
    return 0
