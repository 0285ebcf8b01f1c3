"""The examiner (issue 25): palpates a phantom it knows only from the wrist camera's cloud, maps what
the skin feels, and reports each inclusion's centre, diameter, depth and confidence.

- :mod:`.surface`: the top surface from the cloud (height, normal, extent), as a phantom answers.
- :mod:`.palpations`: presses and slides as the timed paths the follower's replay mode executes.
- :mod:`.planning`: the coarse pass, the grid, and the adaptive presses' acquisition and stopping rule.
- :mod:`.map`: the stiffness map (``examination.stiffness_map``) behind the two calls the examiner makes.
- :mod:`.examiner`: one examination by a strategy (adaptive, learned, grid) in the lockstep rig.
- :mod:`.report`, :mod:`.scoring`: the report, and its score against the phantom's definition.
- :mod:`.bench`: ``palpation bench examine``, the strategies side by side.

A package of its own: it drives the rig (``sim``) and the learned path (``learning``), both of
which read the examination's records, so inside ``examination`` it would close an import cycle.
No rclpy here.
"""
