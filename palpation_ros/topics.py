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
    # A split scenario's link (nodes/site_link.py): each site's pings and its answers to the other's.
    "/link/console/ping": ("sensor_msgs/msg/TimeReference", "state"),
    "/link/console/pong": ("sensor_msgs/msg/TimeReference", "state"),
    "/link/robot/ping": ("sensor_msgs/msg/TimeReference", "state"),
    "/link/robot/pong": ("sensor_msgs/msg/TimeReference", "state"),
}
