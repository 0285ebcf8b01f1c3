"""The skin's readings as stamped standard messages, and every form of them back to an array.

Two sensor_msgs/Image per reading, both frame ``tactile_pad``, stamped with the follower state the
reading was computed from (docs/topics.md):

- ``/tactile/image``: ``32FC1``, rows × cols normal forces (N), which image panels show as the skin;
- ``/tactile/forces``: ``32FC3``, rows × cols × [normal, shear_x, shear_y] (N, pad axes), the whole
  reading; an image because it is one: a stamped, dense, typed rows × cols × channels array.

Bags recorded before these carry ``/tactile/taxels`` (std_msgs/Float32MultiArray, rows × cols × 3,
no header); :func:`taxel_readings` reads all three forms, so the readers take any bag.
This module builds and reads plain fields (no rclpy): the ROS layer and the bag writers wrap them.
"""
from __future__ import annotations

import numpy as np

IMAGE_TOPIC, FORCES_TOPIC, LEGACY_TOPIC = "/tactile/image", "/tactile/forces", "/tactile/taxels"
IMAGE_TYPE, LEGACY_TYPE = "sensor_msgs/msg/Image", "std_msgs/msg/Float32MultiArray"
CHANNELS = ("normal", "shear_x", "shear_y")
ENCODINGS = {1: "32FC1", 3: "32FC3"}


def image_fields(readings: np.ndarray) -> dict:
    """sensor_msgs/Image fields (no header) of a (rows, cols) or (rows, cols, channels) float array."""
    array = np.ascontiguousarray(readings, dtype="<f4")
    rows, cols = array.shape[:2]
    channels = 1 if array.ndim == 2 else array.shape[2]
    return {"height": rows, "width": cols, "encoding": ENCODINGS[channels], "is_bigendian": 0,
            "step": cols * channels * 4, "data": array.tobytes()}


def has_header(msg) -> bool:
    """True for the stamped forms (an Image), False for the legacy Float32MultiArray."""
    return hasattr(msg, "header")


def taxel_readings(msg, rows: int, cols: int, where: str) -> np.ndarray:
    """(rows, cols, channels) float array of any taxel message: a 32FC3 forces or 32FC1 normal Image,
    or a legacy Float32MultiArray (rows × cols × 3); ValueError naming ``where`` and the mismatch."""
    if has_header(msg):
        channels = {v: k for k, v in ENCODINGS.items()}.get(msg.encoding)
        if channels is None or msg.is_bigendian:
            raise ValueError(f"{where}: taxel image encoding {msg.encoding!r}"
                             f"{' big-endian' if msg.is_bigendian else ''}, expected 32FC1 or 32FC3")
        data = np.frombuffer(bytes(msg.data), dtype="<f4")
        if (msg.height, msg.width) != (rows, cols) or msg.step != cols * channels * 4 or len(data) != rows * cols * channels:
            raise ValueError(f"{where}: expected a {rows} × {cols} taxel image, got {msg.height} × {msg.width} "
                             f"(step {msg.step}, {len(data)} values)")
        return data.astype(float).reshape(rows, cols, channels)
    data = np.asarray(msg.data, dtype=float)
    shape = tuple(int(d.size) for d in msg.layout.dim) or (len(data),)
    if shape != (rows, cols, len(CHANNELS)) and not (len(shape) == 1 and len(data) == rows * cols * len(CHANNELS)):
        raise ValueError(f"{where}: expected {rows} × {cols} taxels × 3 channels ({', '.join(CHANNELS)}), "
                         f"got layout {list(shape)} with {len(data)} values")
    if len(data) != rows * cols * len(CHANNELS):
        raise ValueError(f"{where}: layout {list(shape)} but {len(data)} values")
    return data.reshape(rows, cols, len(CHANNELS))


def find_taxel_topic(topics: dict, wanted: str) -> str:
    """The bag's taxel topic: ``wanted`` if the bag has it, else the first stamped or legacy form it has
    (``topics``: name → anything with ``.type``); ValueError saying what the bag has instead."""
    for name in (wanted, FORCES_TOPIC, IMAGE_TOPIC, LEGACY_TOPIC):
        if name in topics and topics[name].type in (IMAGE_TYPE, LEGACY_TYPE):
            return name
    raise ValueError(f"lacks {wanted} ({IMAGE_TYPE}; or the older {LEGACY_TOPIC}, {LEGACY_TYPE}); it has "
                     f"{', '.join(sorted(topics)) or 'no topics'}")

