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


def _print_table(summary: dict) -> None:
    from datetime import datetime, timezone

    from palpation_ros.bags.writer import size_text

    def stamp(ns):
        if ns is None:
            return "-"
        return datetime.fromtimestamp(ns / 1e9, tz=timezone.utc).isoformat(timespec="milliseconds")

    print(f"bag:       {summary['path']}")
    print(f"files:     {len(summary['files'])} ({size_text(summary['size_bytes'])}, "
          f"compression {', '.join(summary['compression']) or 'none'})")
    print(f"duration:  {summary['duration_s']:.3f} s")
    print(f"start:     {stamp(summary['start_ns'])}")
    print(f"end:       {stamp(summary['end_ns'])}")
    print(f"messages:  {summary['message_count']}")
    for f in summary["files"]:
        if f["truncated"]:
            print(f"truncated: {f['path']}: {f['problem']}")
    rows = [(t["name"], t["type"], str(t["count"]), f"{t['rate_hz']:.1f}") for t in summary["topics"]]
    header = ("topic", "type", "count", "Hz")
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(4)]
    print()
    print(f"{header[0]:<{widths[0]}}  {header[1]:<{widths[1]}}  {header[2]:>{widths[2]}}  {header[3]:>{widths[3]}}")
    for r in rows:
        print(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]:>{widths[3]}}")


def run(args) -> int:
    from palpation_ros.bags import info

    if args.bag_command == "info":
        summary = info(args.path)
        if args.json:
            print(json.dumps(summary))
        else:
            _print_table(summary)
        return 0
    raise ValueError(f"unknown bag command {args.bag_command!r}")
