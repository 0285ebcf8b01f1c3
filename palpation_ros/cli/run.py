"""``palpation run <node> [ros args...]``: run one node in the foreground, as ``ros2 run palpation_ros <node>``.

The process becomes ``<python> -m palpation_ros.nodes.<node> <args...>`` (exec: same pid, same
terminal, Ctrl-C goes straight to the node), e.g.::

    palpation run follower_arm --ros-args --params-file config/teleop.yaml -p phantom:=breast_dome
"""
from __future__ import annotations

import argparse
import os
import sys

HELP = "run one node in the foreground (like ros2 run palpation_ros <node>)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("node", help="the node, a module of palpation_ros.nodes (e.g. follower_arm); "
                                     "an unknown name lists them all")
    parser.add_argument("args", nargs=argparse.REMAINDER,
                        help="passed to the node as is (e.g. --ros-args --params-file F -p name:=value)")


def command(node: str, args: list[str]) -> list[str]:
    from palpation_ros.nodes import names

    if node not in names():
        raise ValueError(f"unknown node '{node}'; the nodes are: {', '.join(names())}")
    return [sys.executable, "-m", f"palpation_ros.nodes.{node}", *args]


def run(args) -> int:
    argv = command(args.node, list(args.args))
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(argv[0], argv)
    return 0  # not reached
