"""The phantom cloud as sensor_msgs/PointCloud2 data: x, y, z and normal_x, normal_y, normal_z.

:func:`encode_cloud` writes the float32 little-endian layout :data:`CLOUD_FIELDS`; :func:`decode_cloud`
reads any cloud that has those six fields, whatever their datatypes, offsets and byte order, through a
structured numpy dtype built from the message's own fields. Plain numpy, no rclpy: the nodes fill a
sensor_msgs message with the result, the library an mcap-ros2-support dict or decoded message.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Field(NamedTuple):
    """One sensor_msgs/PointField: ``datatype`` is a PointField constant (FLOAT32 = 7, ...)."""
    name: str
    offset: int
    datatype: int
    count: int


# PointField datatype constants and their numpy types (byte order added per message).
DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
FLOAT32 = 7
NAMES = ("x", "y", "z", "normal_x", "normal_y", "normal_z")
CLOUD_FIELDS = tuple(Field(name, 4 * i, FLOAT32, 1) for i, name in enumerate(NAMES))
POINT_STEP = 4 * len(NAMES)


def encode_cloud(points: np.ndarray, normals: np.ndarray) -> tuple[tuple[Field, ...], int, bytes]:
    """(fields, point_step, data) of the cloud ``points`` (N, 3) with ``normals`` (N, 3)."""
    points, normals = np.asarray(points, dtype=float), np.asarray(normals, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or normals.shape != points.shape:
        raise ValueError(f"a cloud needs (N, 3) points and normals, got {points.shape} and {normals.shape}")
    return CLOUD_FIELDS, POINT_STEP, np.hstack([points, normals]).astype("<f4").tobytes()


def _dtype(msg) -> np.dtype:
    """The structured dtype of the six wanted fields of one point of ``msg``."""
    fields = {f.name: f for f in msg.fields}
    missing = [name for name in NAMES if name not in fields]
    if missing:
        raise ValueError(f"the cloud lacks field(s) {', '.join(missing)}; it has {', '.join(fields) or 'none'}")
    order = ">" if msg.is_bigendian else "<"
    formats = []
    for name in NAMES:
        f = fields[name]
        if f.datatype not in DATATYPES:
            raise ValueError(f"the cloud's field {name} has unsupported datatype {f.datatype} "
                             f"(PointField INT8=1 ... FLOAT64=8)")
        if f.count != 1:
            raise ValueError(f"the cloud's field {name} has count {f.count}, expected 1")
        formats.append(order + DATATYPES[f.datatype])
        if f.offset + np.dtype(formats[-1]).itemsize > msg.point_step:
            raise ValueError(f"the cloud's field {name} (offset {f.offset}) ends beyond its point_step "
                             f"{msg.point_step}")
    return np.dtype({"names": list(NAMES), "formats": formats,
                     "offsets": [fields[name].offset for name in NAMES], "itemsize": msg.point_step})


def decode_cloud(msg) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3), normals (N, 3)) float of a PointCloud2 (a sensor_msgs message or an
    mcap-ros2-support decoded one); ValueError naming a missing field, an unsupported datatype or
    data of the wrong size."""
    dtype = _dtype(msg)
    row_step = getattr(msg, "row_step", msg.width * msg.point_step)
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if raw.size != msg.height * row_step or row_step < msg.width * msg.point_step:
        raise ValueError(f"the cloud has {raw.size} data bytes, expected {msg.height} rows of {row_step} "
                         f"bytes holding {msg.width} points of {msg.point_step}")
    # Rows may be padded past their points (row_step > width * point_step): drop the padding.
    rows = raw.reshape(msg.height, row_step)[:, :msg.width * msg.point_step]
    cloud = np.ascontiguousarray(rows).reshape(-1).view(dtype)
    xyz = np.stack([cloud[name].astype(float) for name in NAMES], axis=1)
    return xyz[:, :3], xyz[:, 3:]
