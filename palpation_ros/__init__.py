"""palpation_ros: robotic palpation research on simulated Franka Panda arms, as ROS 2 nodes.

The library in this package has no rclpy import: control laws, contact and tactile physics, phantoms
and the lockstep rig are plain Python. The rclpy executables live in ``nodes/``.
"""
__version__ = "0.1.0"
