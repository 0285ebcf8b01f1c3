"""The one ROS layer: everything a node needs from rclpy, so that nodes/ holds only short shells.

- :mod:`.node`: the node contract, ``PalpationNode``, that every node of nodes/ is (its loop, its
  diagnostics, its task, finish and close, whether it may share a process);
- :mod:`.qos`: the QoS profiles of ``palpation_ros.topics``' one table, as rclpy profiles;
- :mod:`.params`: library config dataclasses ↔ ROS parameters, with descriptions and ranges;
- :mod:`.messages`: numpy ↔ standard messages (joint states, poses, wrenches, points, paths, clouds);
- :mod:`.diagnostics`: input monitors, counting publishers and the node's /diagnostics status;
- :mod:`.loop`: the fixed-rate loop of the physics nodes, on rclpy's public API;
- :mod:`.process`: a node process's start and stop, and the spin of its node or nodes (several in
  one process: ``python -m palpation_ros.nodes``, ``palpation launch``'s default);
- the tools' own hidden nodes (:mod:`.tool_node`): the launcher's :mod:`.graph_probe` and
  :mod:`.run_watcher`, the graph bench's :mod:`.diagnostics_listener` and :mod:`.bare_pair`, and
  :mod:`.message_costs` (``palpation bench messages``).

Nothing outside this layer and the nodes imports rclpy; nothing in it imports a node.
"""
