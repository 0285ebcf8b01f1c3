"""``palpation plot``: a run's standard figures as PNG, from its bag (no viewer needed).

    palpation plot --bag B [--out DIR] [--phantom NAME]

Writes ``forces.png``, ``tracking.png``, ``taxels.png`` and ``pad_path.png`` into ``DIR`` (default
``<bag>.plots/``); ``palpation_ros/figures/plots.py`` says what each shows.
"""
from __future__ import annotations

from pathlib import Path

HELP = "a run's standard figures (forces, tracking, taxel maps, the pad's path) as PNG from its bag"


def add_arguments(parser) -> None:
    parser.add_argument("--bag", required=True, help="rosbag2 MCAP bag directory or .mcap file")
    parser.add_argument("--out", metavar="DIR", help="where the PNGs go (default: <bag>.plots/)")
    parser.add_argument("--phantom", help="the phantom of the run, a name or a YAML path (default: the one the "
                                          "bag names in its custom_data, else teleop.yaml's)")


def run(args) -> int:
    from palpation_ros.config import node_params, read_params_file
    from palpation_ros.figures.plots import write_figures
    from palpation_ros.figures.series import read_run
    from palpation_ros.phantoms.contact import PadConfig
    from palpation_ros.phantoms.phantom import Phantom

    shared = node_params(read_params_file(None), "/**")
    pad = PadConfig.from_params(shared)
    phantom = Phantom.load(args.phantom) if args.phantom else None  # a wrong name fails before the bag is read
    series = read_run(args.bag, pad.rows, pad.cols)
    phantom = phantom or Phantom.load(series.phantom or shared.get("phantom", "silicone_block"))
    bag = Path(args.bag)
    for path in write_figures(series, phantom, args.out or bag.with_name(bag.name + ".plots")):
        print(f"wrote {path}")
    return 0
