"""Bayesian exploration of palpation actions (seed 002): the framework, the NPZ dataset format, the
analysis, and (``rig``, which needs PyBullet) the simulated point-palpation actions. No rclpy here."""
