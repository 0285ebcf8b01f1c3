"""``palpation examine``: surface coverage and the inclusion map of a palpation bag (a replay or a demonstration).

    palpation examine --bag B [--json] [--plots DIR] [--phantom NAME] [--params-file FILE]

Reads the follower's tool pose and the tactile taxels from any rosbag2 MCAP bag (topics in
``config/examination.yaml``), and reports the share of the phantom's top face the pad touched and the
inclusions found in the stiffness map, in the phantom frame (x repetition, y stroke). PNGs of the
inclusion map and of the coverage go to ``DIR`` (default ``<bag>.examine/``). ``--json`` prints one
object with ``coverage`` (0–1) and ``inclusions`` (``[{"x", "y"}]``, m), plus each inclusion's
``inclusion_contrast`` and ``inclusion_area_m2``, the phantom definition's ``true_inclusions`` with
the distance ``error_m`` to the nearest estimate, ``grid_resolution_m``, the reading counts and ``plots``;
and ``stiffness_map``, the Gaussian-process map's (``examination/stiffness_map.py``): its ``inclusions``,
each with ``x``, ``y``, ``diameter_m``, ``depth_m`` (to the centre), ``cover_m`` (silicone over it) and
``confidence``, and ``true_inclusions`` with the nearest one's ``error_m``, ``diameter_error_m`` and
``depth_error_m``.
"""
from __future__ import annotations

import json
from pathlib import Path

HELP = "surface coverage and inclusion map (PNG, estimated centres) of a palpation bag"


def add_arguments(parser) -> None:
    parser.add_argument("--bag", required=True, help="rosbag2 MCAP bag directory or .mcap file")
    parser.add_argument("--phantom", help="phantom palpated in the bag, a name or a YAML path (default: the one "
                                          "the bag names in its custom_data, else teleop.yaml's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--plots", metavar="DIR", help="where the PNGs go (default: <bag>.examine/)")
    parser.add_argument("--params-file", help="examination params file (default config/examination.yaml)")


def _print_summary(summary: dict) -> None:
    print(f"{summary['bag']}: {summary['readings']} tactile readings over {summary['duration_s']:.1f} s, "
          f"{summary['contact_readings']} in contact, {summary['pressed_readings']} pressing"
          + (" (truncated bag: read up to its last complete chunk)" if summary["truncated"] else ""))
    cell = summary["grid_resolution_m"][0] * 1000
    print(f"coverage: {summary['coverage']:.1%} of {summary['phantom']}'s top surface "
          f"({summary['top_area_m2'] * 1e4:.0f} cm², {cell:.1f} mm cells)")
    print(f"inclusion map: surroundings {summary['background_stiffness_pa_per_m'] / 1e6:.2f} MPa/m "
          f"(normal force per unit indentation); {len(summary['inclusions'])} inclusion(s) found")
    for i, (inc, contrast, area) in enumerate(zip(summary["inclusions"], summary["inclusion_contrast"],
                                                  summary["inclusion_area_m2"])):
        print(f"  {i + 1}: x {inc['x'] * 1000:6.1f} mm, y {inc['y'] * 1000:6.1f} mm, "
              f"{contrast:.2f}× stiffer, {area * 1e6:.0f} mm²")
    for inc in summary["true_inclusions"]:
        error = "none found" if inc["error_m"] is None else f"nearest estimate {inc['error_m'] * 1000:.1f} mm away"
        print(f"  phantom definition: inclusion at x {inc['x'] * 1000:6.1f} mm, y {inc['y'] * 1000:6.1f} mm: {error}")
    if "stiffness_map" in summary:
        _print_stiffness_map(summary["stiffness_map"])
    for path in summary["plots"]:
        print(f"wrote {path}")


def _spread(std_m: float | None) -> str:
    return "" if std_m is None else f" ± {std_m * 1000:.1f}"


def _print_stiffness_map(section: dict) -> None:
    cell = section["resolution_m"][0] * 1000
    print(f"stiffness map (Gaussian process, {cell:.0f} mm cells, {section['observed_cells']} felt): background "
          f"{section['background_modulus_pa'] / 1e3:.1f} kPa; {len(section['inclusions'])} inclusion(s) found")
    for i, inc in enumerate(section["inclusions"]):
        size = ("size and depth not fitted" if inc["diameter_m"] is None else
                f"diameter {inc['diameter_m'] * 1000:4.1f}{_spread(inc['diameter_std_m'])} mm, depth "
                f"{inc['depth_m'] * 1000:4.1f} mm to its centre ({inc['cover_m'] * 1000:.1f}"
                f"{_spread(inc['cover_std_m'])} mm of silicone over it)")
        print(f"  {i + 1}: x {inc['x'] * 1000:6.1f} mm, y {inc['y'] * 1000:6.1f} mm, {size}, "
              f"confidence {inc['confidence']:.2f}")
    for inc in section["true_inclusions"]:
        if inc["error_m"] is None:
            print(f"  phantom definition: inclusion at x {inc['x'] * 1000:6.1f} mm, y {inc['y'] * 1000:6.1f} mm: "
                  f"none found")
            continue
        sizes = ("" if inc["diameter_error_m"] is None else
                 f", diameter {inc['diameter_m'] * 1000:.1f} mm ({inc['diameter_error_m'] * 1000:+.1f}), depth "
                 f"{inc['depth_m'] * 1000:.1f} mm ({inc['depth_error_m'] * 1000:+.1f})")
        print(f"  phantom definition: inclusion at x {inc['x'] * 1000:6.1f} mm, y {inc['y'] * 1000:6.1f} mm: "
              f"nearest estimate {inc['error_m'] * 1000:.1f} mm away{sizes}")


def run(args) -> int:
    from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
    from palpation_ros.examination.plots import write_plots
    from palpation_ros.examination.report import examine_bag

    config = ExaminationConfig.load(args.params_file)
    examination = examine_bag(args.bag, args.phantom, config, progress=not args.json,
                              map_config=StiffnessMapConfig.load(args.params_file))
    bag = Path(args.bag)
    summary = examination.summary()
    summary["plots"] = write_plots(examination, args.plots or bag.with_name(bag.name + ".examine"))
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    return 0
