"""tf2_msgs/msg/TFMessage written into bags without the tf2_msgs package.

No tf2_msgs wheel exists on the package index, so rclpy cannot publish /tf; the recorder writes it
straight into the bag instead. The schema is the full ``ros2msg`` text rosbag2 would embed (the
tf2_msgs ``.msg`` is one line; its nested types come from the installed geometry_msgs and
std_msgs), and messages are standard CDR, so Foxglove and rosbags read them as any /tf.
"""
from __future__ import annotations

import struct

from palpation_ros.bags.msgdefs import SEPARATOR, message_definition
from palpation_ros.bags.qos import make_profile

TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_TOPIC, TF_STATIC_TOPIC = "/tf", "/tf_static"
# tf2_msgs/msg/TFMessage.msg
TF_MESSAGE_TEXT = "geometry_msgs/TransformStamped[] transforms\n"
# What tf2's broadcasters offer: /tf reliable keep-last 100, /tf_static latched.
TF_QOS = {TF_TOPIC: make_profile(depth=100), TF_STATIC_TOPIC: make_profile(depth=1, durability="transient_local")}


def tf_definition() -> str:
    return (TF_MESSAGE_TEXT + f"\n{SEPARATOR}\nMSG: geometry_msgs/TransformStamped\n"
            + message_definition("geometry_msgs/msg/TransformStamped"))


def _align(offset: int, size: int) -> int:
    return -offset % size


class TFEncoder:
    """CDR bytes of a TFMessage from (parent, child, translation m, rotation xyzw) transforms.

    A recorder writes a few hundred of these a second, and mcap-ros2-support's generic encoder spends
    ~0.2 ms on each, so the layout is packed here in one ``struct`` call: little-endian CDR (XCDR1,
    what ROS 2 writes) aligns each primitive to its size from the start of the payload, and with the
    frame names fixed for an arm the padding is too, so one format per list of frame names is built
    once. tests/test_robot_description.py checks the bytes against mcap-ros2-support's encoding.
    """

    def __init__(self):
        self._formats: dict[tuple, tuple[struct.Struct, list]] = {}

    def _format(self, frames: tuple) -> tuple[struct.Struct, list]:
        fmt, offset, names = ["<4sI"], 4, []  # the count; the 4-byte encapsulation header is not payload
        for parent, child in frames:
            fmt.append(f"{_align(offset, 4)}xiI")
            offset += _align(offset, 4) + 8
            for name in (parent, child):
                encoded = name.encode() + b"\0"
                fmt.append(f"I{len(encoded)}s")
                names.append(encoded)
                offset += 4 + len(encoded)
                fmt.append(f"{_align(offset, 4)}x")
                offset += _align(offset, 4)
            fmt.append(f"{_align(offset, 8)}x7d")
            offset += _align(offset, 8) + 56
        return struct.Struct("".join(fmt)), names

    def __call__(self, stamp_ns: int, transforms) -> bytes:
        frames = tuple((t.parent, t.child) for t in transforms)
        if frames not in self._formats:
            self._formats[frames] = self._format(frames)
        packer, names = self._formats[frames]
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        values = [b"\0\1\0\0", len(transforms)]
        for i, t in enumerate(transforms):
            parent, child = names[2 * i], names[2 * i + 1]
            values += [sec, nanosec, len(parent), parent, len(child), child, *t.translation_m, *t.rotation_xyzw]
        return packer.pack(*values)


def header_stamp_ns(cdr: bytes) -> int:
    """The header stamp of a CDR-serialized message that starts with a std_msgs/Header (little-endian
    CDR: a 4-byte encapsulation header, then int32 sec and uint32 nanosec)."""
    sec, nanosec = struct.unpack_from("<iI", cdr, 4)
    return sec * 1_000_000_000 + nanosec
