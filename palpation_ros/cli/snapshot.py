"""``palpation snapshot``: render the follower's world (arm, phantom, inclusions) to a PNG."""
from __future__ import annotations

HELP = "render the follower, the phantom and its inclusions to PNG with PyBullet's CPU renderer"


def add_arguments(parser) -> None:
    parser.add_argument("--phantom", help="phantom name in config/phantoms/ (default: the params file's)")
    parser.add_argument("--out", default="snapshot.png", help="PNG path (default: snapshot.png)")
    parser.add_argument("--time", type=float, default=14.0,
                        help="simulated seconds of the palpation demonstration before the picture (default 14)")
    parser.add_argument("--seed", type=int, help="demonstrator seed")
    parser.add_argument("--width", type=int, default=960)
    parser.add_argument("--height", type=int, default=720)


def run(args) -> int:
    from palpation_ros.sim.render import render_rgb, save_png
    from palpation_ros.sim.rig import TeleopRig

    if args.time < 0 or args.width < 16 or args.height < 16:
        raise ValueError("--time must be >= 0 and the image at least 16 × 16 pixels")
    rig = TeleopRig(phantom=args.phantom, seed=args.seed, program="palpation")
    try:
        rig.run(args.time, record=False)
        image = render_rgb(rig.follower.sim.client, width=args.width, height=args.height)
    finally:
        rig.close()
    print(save_png(image, args.out))
    return 0
