"""Learning the palpation path from demonstrations (seed 000 §2.2–3).

- :mod:`.demonstrations`: scripted demonstrations on the lockstep rig, written as rosbag2 MCAP bags.
- :mod:`.dataset`: the contact span of any bag in the phantom frame, resampled, windowed and split.
- :mod:`.models`: the per-coordinate seed models (RNN, LSTM, GRU, TCN: ``palpation_ros.nn``) and the joint
  x-y-z variant.
- :mod:`.training`: seeded training (the loop is ``palpation_ros.nn.training``) and the model file
  (weights, config, normalisation, data hash).
- :mod:`.path`: the free-running rollout of a whole path from its first window.
- :mod:`.evaluation`: teacher-forced and rollout MAE and exact DTW, tables and plots.
- :mod:`.bench`: training and rollout time (``palpation bench paths``).
"""
