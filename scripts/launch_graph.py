#!/usr/bin/env python3
"""Launch a node graph: the same as ``palpation launch`` (``scripts/launch_graph.py teleop --duration 20``)."""
import sys

from palpation_ros.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["launch", *sys.argv[1:]]))
