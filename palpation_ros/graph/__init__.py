"""The node graph as processes: scenario definitions and the launcher (plain Python, no rclpy).

- :mod:`.scenarios`: which nodes a scenario runs, with which parameters, and which topics must have a
  publisher before the run counts as started (``SCENARIOS``: ``teleop`` for now).
- :mod:`.launcher`: :class:`Launcher` starts each node as its own process with its own log file,
  watches them, and stops them in order (producers first, the recorder last).
- :mod:`.latency`: the latency histograms nodes keep and publish in /diagnostics.
- :mod:`.logs`: reading the node logs (last lines, the ``totals:`` line each node writes at shutdown).
- :mod:`.diagnostics`: reading /diagnostics (a status's key/value pairs).
- :mod:`.running`: a launched run until its duration, a stop signal or its end (``palpation launch``'s loop).
- :mod:`.bench`: ``palpation bench graph``.

What needs a ROS graph (is this topic published yet?) is passed in as a callable by the caller (the
``palpation launch`` command), so this package runs and tests without rclpy.
"""
from palpation_ros.graph.launcher import Launcher, NodeDied, NodeProcess, StartTimeout, graph_env
from palpation_ros.graph.logs import parse_totals, tail
from palpation_ros.graph.scenarios import (RECORDER, SCENARIOS, NodeSpec, Scenario, get_scenario,
                                           recorder_spec)

__all__ = ["Launcher", "NodeDied", "NodeProcess", "NodeSpec", "RECORDER", "SCENARIOS", "Scenario", "StartTimeout",
           "get_scenario", "graph_env", "parse_totals", "recorder_spec", "tail"]
