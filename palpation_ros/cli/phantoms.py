"""``palpation phantoms generate --seed S --count N --out DIR``: random phantoms nobody tuned on.

Writes ``DIR/gen_s{S}_{i:03d}.yaml`` for i = 0..N−1 in the format of ``config/phantoms/`` (the
generator: ``palpation_ros/phantoms/generate.py``; its ranges: ``config/phantom_generator.yaml``).
Any command that takes ``--phantom`` takes one of these paths.
"""
from __future__ import annotations

HELP = "generate random phantoms (blocks and domes with hard inclusions) as YAML files"

GENERATE_DESCRIPTION = """\
Write N random phantoms DIR/gen_s{S}_{i:03d}.yaml (i = 0..N-1) in the format of config/phantoms/, each
checked by the phantom loader. Each is a block or a dome of random size, with its top face at a
random position and yaw within the follower's reach, one silicone layer of random Young's modulus, no
inclusion or a few rigid spheres of random diameter under a random thickness of silicone, and
inclusion-free sites, every site apart from the others and inside the top face's edge. The ranges are
in config/phantom_generator.yaml (or --params-file); as shipped: half domes; 35-65 kPa; no inclusion
on 15 %, else 1-3 spheres 5-15 mm across under 3-10 mm of silicone with >= 3 mm of gel below; 2-4
free sites; site centres >= 20 mm inside the top face's edge and >= 30 mm apart. The reasons are in
docs/examination.md. Phantom i of seed S is drawn from
numpy's SeedSequence((S, i)): the same file whatever N, on any machine with the same ranges. It prints
the files' paths only, not what is in them, so that a held-out set stays unseen. Any command that takes
--phantom takes one of these files' paths."""


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="phantoms_command", metavar="PHANTOMS_COMMAND", required=True)
    generate = sub.add_parser("generate", help="write N random phantoms of a seed as YAML files",
                              description=GENERATE_DESCRIPTION)
    generate.add_argument("--seed", type=int, required=True, metavar="S", help="the set's seed (>= 0)")
    generate.add_argument("--count", type=int, required=True, metavar="N", help="how many phantoms (>= 1)")
    generate.add_argument("--out", required=True, metavar="DIR", help="directory to write them to (created if missing)")
    generate.add_argument("--params-file", metavar="FILE",
                          help="the ranges (default: config/phantom_generator.yaml, section 'generate')")


def run(args) -> int:
    from palpation_ros.phantoms.generate import GeneratorConfig, write_phantoms

    if args.phantoms_command != "generate":
        raise ValueError(f"unknown phantoms command {args.phantoms_command!r}")
    for path, _ in write_phantoms(args.seed, args.count, args.out, GeneratorConfig.load(args.params_file)):
        print(path)
    return 0
