"""numpy ↔ the standard messages of the topic contract (docs/topics.md).

Readers raise ValueError naming what is wrong (missing joints, NaN/Inf), so a node can refuse a
bad message and say so instead of driving an arm with it.
"""
from __future__ import annotations

import array
import importlib
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import Image, JointState, PointCloud2, PointField

from palpation_ros.geometry import matrix_from_quaternion, quaternion_from_matrix
from palpation_ros.robots.panda_model import ARM_JOINTS, FOLLOWER_JOINTS, LEADER_JOINTS, TOOL_FRAME
from palpation_ros.sensors.point_cloud import encode_cloud
from palpation_ros.sensors.taxels import image_fields
from palpation_ros.topics import HEART_FRAME, WORLD_FRAME

NS_PER_S = 1_000_000_000


def message_class(type_name: str):
    """``pkg/msg/Type`` → the generated Python class (ImportError/AttributeError if not installed)."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def time_msg(seconds: float) -> Time:
    sec, nanosec = divmod(int(round(seconds * 1e9)), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def time_seconds(time: Time) -> float:
    return time.sec + 1e-9 * time.nanosec


def stamp_seconds(header) -> float:
    return time_seconds(header.stamp)


def stamp_ns(header) -> int:
    return header.stamp.sec * NS_PER_S + header.stamp.nanosec


# -- joint states ----------------------------------------------------------------------------------
KNOWN_ORDERS = (list(ARM_JOINTS), list(LEADER_JOINTS), list(FOLLOWER_JOINTS))


def joint_state_msg(stamp: Time, q: np.ndarray, dq: np.ndarray, effort: np.ndarray,
                    names: tuple[str, ...] = ARM_JOINTS) -> JointState:
    """``names``: the arm's prefixed joints (LEADER_JOINTS, FOLLOWER_JOINTS) in the graph."""
    msg = JointState(name=list(names), position=q.tolist(), velocity=dq.tolist(), effort=effort.tolist())
    msg.header.stamp = stamp
    return msg


def read_joint_state(msg: JointState) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) of the seven arm joints in ARM_JOINTS order; ValueError naming what is missing or bad.

    Names match with or without an arm prefix (``follower/panda_joint1`` or, in bags recorded before
    the prefixes, ``panda_joint1``)."""
    if list(msg.name) in KNOWN_ORDERS and len(msg.position) == 7 and len(msg.velocity) == 7:
        q, dq = np.array(msg.position), np.array(msg.velocity)
    else:
        index = {name.rsplit("/", 1)[-1]: i for i, name in enumerate(msg.name)}
        missing = [name for name in ARM_JOINTS if name not in index]
        if missing or len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
            raise ValueError(f"joint state lacks {missing or 'positions/velocities for every name'}")
        order = [index[name] for name in ARM_JOINTS]
        q, dq = np.array(msg.position)[order], np.array(msg.velocity)[order]
    if not (np.isfinite(q).all() and np.isfinite(dq).all()):
        raise ValueError("joint state contains NaN/Inf")
    return q, dq


# -- poses and wrenches ----------------------------------------------------------------------------
def pose_msg(stamp: Time, position: np.ndarray, rotation: np.ndarray, frame_id: str = WORLD_FRAME) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position.tolist()
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_matrix(rotation).tolist()
    return msg


def read_pose(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """(position m, rotation matrix); ValueError on a NaN/Inf position."""
    p, o = msg.pose.position, msg.pose.orientation
    position = np.array([p.x, p.y, p.z])
    if not np.isfinite(position).all():
        raise ValueError("pose position contains NaN/Inf")
    return position, matrix_from_quaternion([o.x, o.y, o.z, o.w])


def wrench_msg(stamp: Time, wrench: np.ndarray, frame_id: str = WORLD_FRAME) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in wrench)
    return msg


def read_wrench(msg: WrenchStamped) -> np.ndarray:
    """[fx, fy, fz, tx, ty, tz] (N, N·m); ValueError on NaN/Inf."""
    f, t = msg.wrench.force, msg.wrench.torque
    wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
    if not np.isfinite(wrench).all():
        raise ValueError("wrench contains NaN/Inf")
    return wrench


# -- points (the heart's POI, mm) ------------------------------------------------------------------
def point_msg(stamp_s: float, xyz, frame_id: str = HEART_FRAME) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp = time_msg(stamp_s)
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
    return msg


def read_point(msg: PointStamped) -> tuple[float, float, float]:
    """(x, y, z); ValueError on NaN/Inf."""
    xyz = (msg.point.x, msg.point.y, msg.point.z)
    if not all(math.isfinite(v) for v in xyz):
        raise ValueError("point contains NaN/Inf")
    return xyz


# -- paths -----------------------------------------------------------------------------------------
def path_msg(now_s: float, frame_id: str, positions_m: np.ndarray, rotations: np.ndarray | None = None,
             period_s: float = 0.05, start_s: float = 0.0, times_s: np.ndarray | None = None) -> Path:
    """nav_msgs/Path of pad poses ``period_s`` apart, or at ``times_s`` (s from the first) when given
    (the follower's replay contract, docs/topics.md).

    ``rotations`` None leaves every quaternion zero: "keep the pad's orientation". ``start_s`` is the
    ROS time pose 0 should be reached (0 = as soon as the follower can); pose i is stamped
    start + its time (from ``now_s`` when start is 0), so the stamps carry the timing.
    """
    msg = Path()
    msg.header.stamp = time_msg(start_s)
    msg.header.frame_id = frame_id
    base = start_s or now_s
    offsets = np.arange(len(positions_m)) * period_s if times_s is None else np.asarray(times_s, float)
    for i, position in enumerate(np.asarray(positions_m, dtype=float)):
        pose = PoseStamped()
        pose.header.stamp = time_msg(base + offsets[i])
        pose.header.frame_id = frame_id
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = (quaternion_from_matrix(rotations[i]).tolist() if rotations is not None
                              else (0.0, 0.0, 0.0, 0.0))
        msg.poses.append(pose)
    return msg


def read_path(msg: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(positions (N, 3), quaternions xyzw (N, 4), pose stamps s (N,), header stamp s) of a nav_msgs/Path."""
    positions = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses]).reshape(-1, 3)
    quaternions = np.array([[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w]
                            for p in msg.poses]).reshape(-1, 4)
    stamps = np.array([stamp_seconds(p.header) for p in msg.poses])
    return positions, quaternions, stamps, stamp_seconds(msg.header)


# -- the phantom's cloud (the codec is the library's: sensors/point_cloud.py) ---------------------
def cloud_msg(stamp: Time, points: np.ndarray, normals: np.ndarray, frame_id: str = WORLD_FRAME) -> PointCloud2:
    """PointCloud2 with float32 x, y, z, normal_x, normal_y, normal_z."""
    fields, point_step, data = encode_cloud(points, normals)
    msg = PointCloud2(height=1, width=len(points), is_bigendian=False, is_dense=True, point_step=point_step,
                      row_step=point_step * len(points), data=data,
                      fields=[PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count)
                              for f in fields])
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg


# -- the skin (the forms are the library's: sensors/taxels.py) -------------------------------------
def taxel_image_msg(stamp: Time, readings: np.ndarray) -> Image:
    """sensor_msgs/Image (frame tactile_pad) of (rows, cols) normal forces (32FC1) or of (rows, cols, 3)
    readings (32FC3), stamped with the follower state they were computed from."""
    msg = Image(**image_fields(readings))
    msg.header.stamp = stamp
    msg.header.frame_id = TOOL_FRAME
    return msg


# -- the stiffness map (examination/stiffness_map.py's snapshot; docs/topics.md) ------------------
def map_origin(msg_origin, grid, height_m: float) -> None:
    """A grid's cell (0, 0) corner at ``height_m`` in the map's frame, axes as the frame's."""
    msg_origin.position.x, msg_origin.position.y = (float(v) for v in grid.origin_m)
    msg_origin.position.z = float(height_m)
    msg_origin.orientation.w = 1.0


def occupancy_grid_msg(stamp: Time, frame_id: str, grid, probability: np.ndarray, height_m: float):
    """nav_msgs/OccupancyGrid of P(inclusion) per cell of ``grid`` (shape (nx, ny), NaN off the top):
    0-100, -1 off the top, as RViz and Foxglove draw a map (row-major with x fastest)."""
    from nav_msgs.msg import OccupancyGrid

    msg = OccupancyGrid()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    msg.info.map_load_time = stamp
    msg.info.resolution = float(np.mean(grid.cell_m))
    msg.info.width, msg.info.height = int(grid.shape[0]), int(grid.shape[1])
    map_origin(msg.info.origin, grid, height_m)
    cells = np.where(np.isfinite(probability), np.round(np.nan_to_num(probability) * 100.0), -1).astype(np.int8)
    msg.data = array.array("b", cells.T.tobytes())   # rclpy's own storage for int8[]: no per-cell check
    return msg


def float_image_msg(stamp: Time, frame_id: str, values: np.ndarray) -> Image:
    """sensor_msgs/Image 32FC1 of a (nx, ny) grid: row v is y index v, column u is x index u (NaN kept)."""
    image = np.ascontiguousarray(np.asarray(values, dtype=np.float32).T)
    msg = Image(height=image.shape[0], width=image.shape[1], encoding="32FC1", is_bigendian=0,
                step=4 * image.shape[1], data=image.tobytes())
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    return msg


def inclusion_markers_msg(stamp: Time, frame_id: str, inclusions: list[dict], namespace: str = "inclusions"):
    """visualization_msgs/MarkerArray: a DELETEALL, then per inclusion (dict: x_m, y_m, z_m, diameter_m,
    confidence) a sphere at its centre sized by its diameter and a text with its figures above it."""
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL, ns=namespace)
    clear.header.stamp, clear.header.frame_id = stamp, frame_id
    out.markers.append(clear)
    for i, inc in enumerate(inclusions):
        diameter = inc.get("diameter_m") or 0.005   # a fit that could not size it: a 5 mm mark
        for kind, marker_id in ((Marker.SPHERE, 2 * i), (Marker.TEXT_VIEW_FACING, 2 * i + 1)):
            marker = Marker(ns=namespace, id=marker_id, type=kind, action=Marker.ADD)
            marker.header.stamp, marker.header.frame_id = stamp, frame_id
            marker.pose.position.x, marker.pose.position.y = float(inc["x_m"]), float(inc["y_m"])
            marker.pose.position.z = float(inc["z_m"])
            marker.pose.orientation.w = 1.0
            if kind == Marker.SPHERE:
                marker.scale.x = marker.scale.y = marker.scale.z = float(diameter)
                marker.color.r, marker.color.g, marker.color.b, marker.color.a = 0.9, 0.1, 0.1, 0.8
            else:
                marker.pose.position.z += float(diameter) / 2 + 0.012
                marker.scale.z = 0.006
                marker.color.r = marker.color.g = marker.color.b = marker.color.a = 1.0
                depth = inc.get("depth_m")
                marker.text = (f"{diameter * 1000:.1f} mm" + (f", {depth * 1000:.1f} mm deep" if depth else "")
                               + f", p={inc['confidence']:.2f}")
            out.markers.append(marker)
    return out
