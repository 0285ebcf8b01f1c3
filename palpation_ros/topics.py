"""The topic contract as data: every topic of the graph, its message type and its QoS class, and the
frames named in headers. The one table of QoS profiles is here too, as plain rosbag2-style dicts, so
that both the ROS layer (``palpation_ros/ros/qos.py`` turns them into rclpy profiles) and the bag
writers of the library (synthetic demonstrations) use the same policies without importing rclpy.

QoS classes, as franka_ros2 does it:
- ``state``: high-rate state streams, best-effort keep-last 1 (a late sample is worth nothing);
- ``state_reader``: readers of those streams keep 2 s (1000 samples), so none is overwritten unseen
  when a loaded 2-core machine stalls the reader (with 100 the follower lost 0.3-0.9 % of the
  leader's states; with 1000, none in two runs of 14 000);
- ``command``: commands (the hand's and the wall's wrenches, 500 Hz), reliable keep-last 500: a
  writer keeps 1 s, so a sample lost on a link between two sites is still there when the reader asks
  for it again (with 10, 20 ms of history, the robot's bag lacked 8 % more of them at 5 % loss);
- ``samples``: the heart-motion samples, reliable keep-last 100 (4 s at 25 Hz): a stalled reader
  gets them late rather than losing them, as a lost sample is a gap to the predictor;
- ``latched``: the robot description, the phantom cloud, paths and their status, reliable
  transient-local keep-last 1.

Two classes of stream (docs/topics.md gives each topic's class and the reason for its rate):
- a **control** stream is read by a control loop, and keeps that loop's rate: the leader's state at the
  follower, the hand's and the wall's wrenches at the leader;
- an **observer** stream is read only by the recorder, the viewer, the operator's screen and the
  offline tools, and goes at the rate they need (``OBSERVER_TOPICS``). A node that needs such a
  quantity at control rate computes it from what it already has (the wall: the leader's pad pose by
  forward kinematics of its joint state). On this VM every message costs its sender and each reader a
  wake-up, so the graph's CPU follows its message count.
"""
from __future__ import annotations

from palpation_ros.bags.qos import make_profile

WORLD_FRAME = "world"
PHANTOM_FRAME = "phantom"
HEART_FRAME = "heart_camera"

QOS = {
    "state": make_profile(depth=1, reliability="best_effort"),
    "state_reader": make_profile(depth=1000, reliability="best_effort"),
    "command": make_profile(depth=500),
    "samples": make_profile(depth=100),
    "latched": make_profile(depth=1, durability="transient_local"),
}

# The arms' pad poses and the contact wrench go at /tf's rate (the recorder's ``tf_rate_hz``): 125 Hz
# is 8 ms between poses, 0.08 mm at the pad's 1 cm/s, which linear interpolation recovers; the contact
# wrench carries the strongest sample of its window (``sensors/peak_hold.py``), so the peak force of a
# run survives. The skin's images and wrench are at its own 100 Hz loop.
OBSERVER_RATE_HZ = 125.0
OBSERVER_TOPICS = frozenset({"/leader/ee_pose", "/follower/ee_pose", "/follower/contact_wrench",
                             "/tactile/image", "/tactile/forces", "/tactile/wrench"})


def observer_every(state_rate_hz: float, observer_rate_hz: float) -> int:
    """How many states apart the observer samples are; ValueError unless the rates divide exactly."""
    if not observer_rate_hz > 0:
        raise ValueError(f"observer_rate_hz must be > 0 Hz, got {observer_rate_hz}")
    every = state_rate_hz / observer_rate_hz
    if every < 1 or abs(every - round(every)) > 1e-9:
        raise ValueError(f"observer_rate_hz ({observer_rate_hz} Hz) must divide the state rate "
                         f"({state_rate_hz} Hz) by a whole number >= 1")
    return round(every)


# Every topic a scenario publishes: its type and the QoS class its writers offer. The launcher uses
# them to have the recorder subscribed before the node that publishes starts.
TOPICS: dict[str, tuple[str, str]] = {
    "/leader/joint_states": ("sensor_msgs/msg/JointState", "state"),
    "/leader/ee_pose": ("geometry_msgs/msg/PoseStamped", "state"),
    "/leader/operator_wrench": ("geometry_msgs/msg/WrenchStamped", "command"),
    "/leader/feedback_wrench": ("geometry_msgs/msg/WrenchStamped", "command"),
    "/follower/joint_states": ("sensor_msgs/msg/JointState", "state"),
    "/follower/ee_pose": ("geometry_msgs/msg/PoseStamped", "state"),
    "/follower/contact_wrench": ("geometry_msgs/msg/WrenchStamped", "state"),
    "/phantom/points": ("sensor_msgs/msg/PointCloud2", "latched"),
    # The scene's URDF (robots/description.py); the recorder derives /tf and /tf_static from it.
    "/robot_description": ("std_msgs/msg/String", "latched"),
    # The skin, stamped with the follower state it was computed from (sensors/taxels.py): normal forces
    # (32FC1) and the whole reading, [normal, shear_x, shear_y] (32FC3).
    "/tactile/image": ("sensor_msgs/msg/Image", "state"),
    "/tactile/forces": ("sensor_msgs/msg/Image", "state"),
    "/tactile/wrench": ("geometry_msgs/msg/WrenchStamped", "state"),
    # Heart motion (mm, frame heart_camera), 25 Hz.
    "/heart/poi": ("geometry_msgs/msg/PointStamped", "samples"),
    "/heart/aux1": ("geometry_msgs/msg/PointStamped", "samples"),
    "/heart/aux2": ("geometry_msgs/msg/PointStamped", "samples"),
    "/heart/aux3": ("geometry_msgs/msg/PointStamped", "samples"),
    "/heart/poi_predicted": ("geometry_msgs/msg/PointStamped", "samples"),
    # The follower's replay mode: timed pad paths in, their execution state out (JSON).
    "/path/generated": ("nav_msgs/msg/Path", "latched"),
    "/follower/path_status": ("std_msgs/msg/String", "latched"),
    # The live stiffness map (nodes/stiffness_map.py, frame phantom) and the examiner's report (JSON).
    "/stiffness_map/probability": ("nav_msgs/msg/OccupancyGrid", "latched"),
    "/stiffness_map/mean": ("sensor_msgs/msg/Image", "latched"),
    "/stiffness_map/std": ("sensor_msgs/msg/Image", "latched"),
    "/stiffness_map/inclusions": ("visualization_msgs/msg/MarkerArray", "latched"),
    "/examiner/report": ("std_msgs/msg/String", "latched"),
    # A split scenario's link (nodes/site_link.py): each site's pings and its answers to the other's.
    "/link/console/ping": ("sensor_msgs/msg/TimeReference", "state"),
    "/link/console/pong": ("sensor_msgs/msg/TimeReference", "state"),
    "/link/robot/ping": ("sensor_msgs/msg/TimeReference", "state"),
    "/link/robot/pong": ("sensor_msgs/msg/TimeReference", "state"),
}
