"""``palpation bag``: inspect rosbag2 MCAP bags (``palpation bag info PATH [--json]``)."""
from __future__ import annotations

import json

HELP = "inspect rosbag2 MCAP bags recorded by the recorder node (bag info)"


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="bag_command", metavar="BAG_COMMAND", required=True)
    info = sub.add_parser("info", help="topics, types, counts, rates and duration of a bag",
                          description="Summarise a bag directory (metadata.yaml + .mcap files) or one .mcap file. "
                                      "Counts and times come from the MCAP files themselves; a file cut short "
                                      "by a crash is read up to its last complete chunk and reported as truncated.")
    info.add_argument("path", help="bag directory, its metadata.yaml, or a single .mcap file")
    info.add_argument("--json", action="store_true",
                      help="print one JSON object: topics [{name, type, count, rate_hz}], duration_s, ...")


def run(args) -> int:
    from palpation_ros.bags import info
    from palpation_ros.bags.info_table import info_table

    if args.bag_command == "info":
        summary = info(args.path)
        if args.json:
            print(json.dumps(summary))
        else:
            print(info_table(summary))
        return 0
    raise ValueError(f"unknown bag command {args.bag_command!r}")
