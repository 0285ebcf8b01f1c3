"""A bag's summary (``bags.info``) as text: what ``palpation bag info`` prints, and ``palpation launch`` after
a recorded run."""
from __future__ import annotations

from datetime import datetime, timezone

from palpation_ros.bags.writer import size_text


def info_table(summary: dict) -> str:
    """The bag, its files, span and message count, then one row per topic: type, count, rate (Hz)."""

    def stamp(ns):
        if ns is None:
            return "-"
        return datetime.fromtimestamp(ns / 1e9, tz=timezone.utc).isoformat(timespec="milliseconds")

    lines = [f"bag:       {summary['path']}",
             f"files:     {len(summary['files'])} ({size_text(summary['size_bytes'])}, "
             f"compression {', '.join(summary['compression']) or 'none'})",
             f"duration:  {summary['duration_s']:.3f} s",
             f"start:     {stamp(summary['start_ns'])}",
             f"end:       {stamp(summary['end_ns'])}",
             f"messages:  {summary['message_count']}"]
    lines += [f"truncated: {f['path']}: {f['problem']}" for f in summary["files"] if f["truncated"]]
    rows = [(t["name"], t["type"], str(t["count"]), f"{t['rate_hz']:.1f}") for t in summary["topics"]]
    header = ("topic", "type", "count", "Hz")
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(4)]
    lines.append("")
    lines += [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}  {r[3]:>{widths[3]}}"
              for r in [header] + rows]
    return "\n".join(lines)
