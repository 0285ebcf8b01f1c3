"""``palpation launch``'s summary once the graph stopped: each node's totals, then the bag's topics."""
from __future__ import annotations

from pathlib import Path


def print_bag(bag: Path) -> None:
    from palpation_ros.bags import info
    from palpation_ros.bags.info_table import info_table

    try:
        summary = info(bag)
    except (FileNotFoundError, ValueError) as err:
        print(f"bag {bag}: cannot read it: {err}")
        return
    print()
    print(info_table(summary))


def print_summary(launcher, bag: Path | None, bag_table: bool = True) -> None:
    """What each node reported, then the bag's topics (``bag_table``; reading the bag takes a few
    tenths of a second, which a run that lost a node skips: it exits at once)."""
    from palpation_ros.graph.logs import tail, totals_line

    print("\nnodes:")
    for node in launcher.nodes:
        if node.popen is None or (node.stopping and not node.released):  # not spawned, or killed at its gate
            continue
        stopped = "" if node.stop_s is None else f", stopped {node.stop_s:.2f} s after SIGINT"
        print(f"  {node.name} (pid {node.pid}, {node.exit_text()}{stopped})")
        if node.spec.parts:  # a process of several nodes: each one's totals
            for name in node.spec.node_names:
                print(f"    {name}: {totals_line(node.log_path, name) or '(no totals line in its log)'}")
        elif (line := totals_line(node.log_path)) is not None:
            print(f"    {line}")
        elif node.name == "recorder":
            closed = [l for l in tail(node.log_path, 200) if "bag closed" in l]
            print(f"    {closed[-1].split(']: ', 1)[-1] if closed else 'no bag closed line in its log'}")
        else:
            print("    (no totals line in its log)")
        results = [l for l in tail(node.log_path, 50) if "]: result: " in l]  # what a node measured
        if results:
            print(f"    {results[-1].split(']: ', 1)[-1]}")
    if bag is not None and bag.exists():
        if bag_table:
            print_bag(bag)
        else:
            print(f"\nbag: {bag} (its topics: palpation bag info {bag})")
