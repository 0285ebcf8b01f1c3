"""The graph's messages into the scene, at the view's rates.

Messages are read by their fields, so this takes rclpy's messages (the live node) and
mcap-ros2-support's decoded ones (a bag) alike. Each is shown at its header stamp; a message without
a header (the taxels) at the time it was received or logged.

- joint states: the first seven positions are the arm joints, in the URDF's order (the finger joints,
  if any, follow them), whatever the names say; an arm is posed at most ``pose_rate_hz`` times a second;
- the pads' positions come from pinocchio's forward kinematics of those states; the tracking error is
  the distance between the leader's and the follower's pads (mm) at each follower pose shown;
- forces and taxels are shown at most ``plot_rate_hz`` times a second;
- latency: the follower's /diagnostics carries its histogram of leader-state latencies since start;
  the difference of two consecutive ones gives each second's p50 and p99;
- the stiffness map (nodes/stiffness_map.py, phantom frame): P(inclusion) per cell as coloured
  points on the phantom's top, and the inclusions found as spheres, at most ``MAP_RATE_HZ``; with no
  phantom given, the phantom frame is drawn as the world's.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.graph.diagnostics import status_values
from palpation_ros.graph.latency import histogram_percentile_ms, parse_histogram
from palpation_ros.phantoms.contact import PadConfig
from palpation_ros.sensors.point_cloud import decode_cloud
from palpation_ros.sensors.taxels import IMAGE_TOPIC, LEGACY_TOPIC, taxel_readings

# The topics the view reads (all of them are in palpation_ros.topics.TOPICS but /diagnostics).
MAP_TOPIC, FOUND_TOPIC = "/stiffness_map/probability", "/stiffness_map/inclusions"
TOPICS = ("/leader/joint_states", "/follower/joint_states", "/follower/contact_wrench", "/leader/feedback_wrench",
          IMAGE_TOPIC, LEGACY_TOPIC, "/phantom/points", "/diagnostics",  # the legacy taxels: older bags
          MAP_TOPIC, FOUND_TOPIC)
MAP_RATE_HZ = 2.0   # the map changes with presses, not ticks: twice a second shows it build up
ARM_JOINT_COUNT = 7
LATENCY_SOURCE = ("follower_arm", "leader_joint_states latency_histogram")  # (node, key) in /diagnostics


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def arm_positions(msg) -> np.ndarray:
    """The seven arm joint positions (rad) of a JointState, by order; ValueError if fewer or not finite."""
    q = np.asarray(msg.position[:ARM_JOINT_COUNT], dtype=float)
    if len(q) != ARM_JOINT_COUNT or not np.isfinite(q).all():
        raise ValueError(f"joint state needs {ARM_JOINT_COUNT} finite arm positions first, got {list(msg.position)}")
    return q


def taxel_normals(msg, pad: PadConfig = PadConfig()) -> np.ndarray:
    """(rows, cols) normal forces (N) of any taxel message: /tactile/image, or the legacy
    /tactile/taxels of older bags (``sensors/taxels.py``)."""
    return taxel_readings(msg, pad.rows, pad.cols, "taxels")[..., 0]


def wrench_force(msg) -> np.ndarray:
    f = msg.wrench.force
    force = np.array([f.x, f.y, f.z], dtype=float)
    if not np.isfinite(force).all():
        raise ValueError("wrench contains NaN/Inf")
    return force


class Every:
    """True at most once per ``1 / rate_hz`` of message time (and again after time went back)."""

    def __init__(self, rate_hz: float):
        self.period_s = 1.0 / rate_hz
        self.last_s = None

    def due(self, t_s: float) -> bool:
        if self.last_s is None or t_s - self.last_s >= self.period_s or t_s < self.last_s:
            self.last_s = t_s
            return True
        return False


class GraphFeed:
    """Hands each message (``handle``) to the scene. ``model``: a PandaModel (the pads' kinematics);
    ``phantom``: the Phantom whose inclusions go with the cloud (None: the cloud alone)."""

    def __init__(self, scene, model, phantom=None, pose_rate_hz: float = 30.0, plot_rate_hz: float = 100.0):
        self.scene, self.model, self.phantom = scene, model, phantom
        self.pose_due = {arm: Every(pose_rate_hz) for arm in ("leader", "follower")}
        self.plot_due = {kind: Every(plot_rate_hz) for kind in ("contact", "feedback", "taxels")}
        self.plot_due.update({kind: Every(MAP_RATE_HZ) for kind in ("map", "found")})
        self.pads: dict[str, np.ndarray] = {}  # each arm's latest pad position (m)
        self.latency_histogram = None
        self.shown = dict.fromkeys(TOPICS, 0)  # messages shown per topic (the rest were thinned out)
        self.handlers = {"/leader/joint_states": lambda m, t: self.joint_state("leader", m),
                         "/follower/joint_states": lambda m, t: self.joint_state("follower", m),
                         "/follower/contact_wrench": lambda m, t: self.force("contact", "follower", m),
                         "/leader/feedback_wrench": lambda m, t: self.force("feedback", "leader", m),
                         IMAGE_TOPIC: self.taxels, LEGACY_TOPIC: self.taxels, "/phantom/points": lambda m, t: self.cloud(m),
                         "/diagnostics": lambda m, t: self.diagnostics(m), MAP_TOPIC: lambda m, t: self.map(m),
                         FOUND_TOPIC: self.found}

    def handle(self, topic: str, msg, received_s: float) -> bool:
        """Show one message of ``topic``; False if it was thinned out. ValueError on a bad message."""
        shown = self.handlers[topic](msg, received_s)
        self.shown[topic] += bool(shown)
        return bool(shown)

    def joint_state(self, arm: str, msg) -> bool:
        q = arm_positions(msg)
        self.pads[arm] = self.model.tool_pose(q)[0]
        t = stamp_s(msg)
        if not self.pose_due[arm].due(t):
            return False
        self.scene.log_arm(arm, t, q)
        if arm == "follower" and "leader" in self.pads:
            self.scene.log_scalar("tracking/error_mm", t, 1e3 * np.linalg.norm(self.pads["leader"] - self.pads["follower"]))
        return True

    def force(self, kind: str, arm: str, msg) -> bool:
        t = stamp_s(msg)
        if arm not in self.pads or not self.plot_due[kind].due(t):
            return False
        self.scene.log_force(kind, t, arm, self.pads[arm], wrench_force(msg))
        return True

    def taxels(self, msg, received_s: float) -> bool:
        if not self.plot_due["taxels"].due(received_s):
            return False
        self.scene.log_taxels(received_s, taxel_normals(msg))
        return True

    def cloud(self, msg) -> bool:
        points, _ = decode_cloud(msg)
        inclusions = self.phantom.inclusions if self.phantom is not None else []
        centres = np.array([self.phantom.to_world(inc.center_m) for inc in inclusions]).reshape(-1, 3)
        self.scene.log_phantom(points, centres, np.array([inc.diameter_m for inc in inclusions]))
        return True

    def to_world(self, points_m: np.ndarray) -> np.ndarray:
        return self.phantom.to_world(points_m) if self.phantom is not None else points_m

    def map(self, msg) -> bool:
        """An OccupancyGrid (P(inclusion) 0-100 per cell, -1 off the top) as points on the phantom's top."""
        t = stamp_s(msg)
        if not self.plot_due["map"].due(t):
            return False
        info = msg.info
        cells = np.asarray(msg.data, dtype=float).reshape(info.height, info.width)   # (y, x)
        if not np.isfinite(cells).all() or info.resolution <= 0:
            raise ValueError("stiffness map: non-finite cells or resolution")
        iy, ix = np.nonzero(cells >= 0)
        origin = info.origin.position
        xyz = np.c_[origin.x + (ix + 0.5) * info.resolution, origin.y + (iy + 0.5) * info.resolution,
                    np.full(len(ix), origin.z + 0.001)]
        self.scene.log_map(t, self.to_world(xyz), cells[iy, ix] / 100.0, info.resolution)
        return True

    def found(self, msg, received_s: float) -> bool:
        """The map's inclusions (MarkerArray: their spheres) as spheres in the world."""
        spheres = [m for m in msg.markers if m.type == 2]   # visualization_msgs/Marker.SPHERE
        t = stamp_s(spheres[0]) if spheres else received_s
        if not self.plot_due["found"].due(t):
            return False
        centres = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in spheres]).reshape(-1, 3)
        self.scene.log_found(t, self.to_world(centres), np.array([m.scale.x for m in spheres]),
                             [m.text for m in msg.markers if m.type == 9])   # Marker.TEXT_VIEW_FACING
        return True

    def diagnostics(self, msg) -> bool:
        node, key = LATENCY_SOURCE
        for status in msg.status:
            values = status_values(status)
            if status.name != node or key not in values:
                continue
            histogram = parse_histogram(values[key])
            previous, self.latency_histogram = self.latency_histogram, histogram
            if previous is None or len(previous) != len(histogram) or (histogram - previous).sum() <= 0:
                return False
            window = histogram - previous
            t = stamp_s(msg)
            self.scene.log_scalar("latency/p50_ms", t, histogram_percentile_ms(window, 50))
            self.scene.log_scalar("latency/p99_ms", t, histogram_percentile_ms(window, 99))
            return True
        return False
