"""The transform tree of a robot description, posed by joint states, as tf2 (/tf, /tf_static) carries it.

As robot_state_publisher does, each joint of the URDF is one transform, from its parent link to its
child link, computed here with pinocchio's forward kinematics. The tree under each child of the root
link that holds moving joints is one arm (in the graph's description: ``leader/`` and ``follower/``,
the pad included under the follower); a joint state poses *every* link of its arm, fixed ones
included, so one /tf message per state holds the whole arm. What hangs off the root without moving
joints (the phantom, the heart camera) is static. :class:`TransformRecorder` writes both into a
bag, as the recorder does (``bags/tf.py`` says why there and not over DDS).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from palpation_ros.bags.tf import TF_QOS, TF_STATIC_TOPIC, TF_TOPIC, TF_TYPE, TFEncoder, header_stamp_ns, tf_definition
from palpation_ros.bags.writer import BagWriter

MOVING = ("revolute", "continuous", "prismatic")


class Transform(NamedTuple):
    parent: str
    child: str
    translation_m: np.ndarray  # child origin in parent axes
    rotation_xyzw: np.ndarray  # child axes in parent axes


class SceneTransforms:
    """Parent → child transforms of every joint of a URDF; ValueError if pinocchio cannot load it."""

    def __init__(self, urdf_xml: str):
        try:
            root = ET.fromstring(urdf_xml)
            self.model = pin.buildModelFromXML(urdf_xml)
        except (ET.ParseError, ValueError, RuntimeError) as err:
            raise ValueError(f"robot description does not load as a URDF: {err}") from None
        self.data = self.model.createData()
        self.q = pin.neutral(self.model)
        joints = [(j.get("name"), j.find("parent").get("link"), j.find("child").get("link"), j.get("type"))
                  for j in root.findall("joint")]
        children = {}
        for joint in joints:
            children.setdefault(joint[1], []).append(joint)
        child_links = {joint[2] for joint in joints}
        roots = [link.get("name") for link in root.findall("link") if link.get("name") not in child_links]
        if len(roots) != 1:
            raise ValueError(f"robot description has {len(roots)} root links ({', '.join(roots)}), not one")
        self.root = roots[0]
        # One group per joint on the root: the joints of the subtree below it.
        self.arms: dict[str, list[tuple]] = {}   # moving joint name -> its arm's joints
        self.static: list[tuple] = []
        for top in children.get(self.root, []):
            subtree, stack = [], [top]
            while stack:
                joint = stack.pop()
                subtree.append(joint)
                stack.extend(children.get(joint[2], []))
            moving = [name for name, _, _, kind in subtree if kind in MOVING]
            if moving:
                self.arms.update({name: subtree for name in moving})
            else:
                self.static.extend(subtree)
        self._index_q = {name: self.model.joints[self.model.getJointId(name)].idx_q for name in self.arms}
        self._frame = {name: self.model.getFrameId(name) for name in
                       {link for joint in joints for link in joint[1:3]}}
        # A fixed joint's transform is the same at every state: computed once, reused in each message.
        pin.framesForwardKinematics(self.model, self.data, self.q)
        self._fixed = {joint[0]: transform for joint in joints
                       for transform in self._transforms([joint]) if joint[3] not in MOVING}

    def _transforms(self, joints: list[tuple]) -> list[Transform]:
        out = []
        for _, parent, child, _ in joints:
            placement = self.data.oMf[self._frame[parent]].actInv(self.data.oMf[self._frame[child]])
            out.append(Transform(parent, child, placement.translation.copy(),
                                 pin.Quaternion(placement.rotation).coeffs().copy()))
        return out

    def static_transforms(self) -> list[Transform]:
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return self._transforms(self.static)

    def knows(self, joint_names) -> bool:
        """True if every name is a moving joint of the description (an old bag's unprefixed names are not)."""
        return bool(joint_names) and all(name in self.arms for name in joint_names)

    def arm_transforms(self, joint_names, positions) -> list[Transform]:
        """Every transform of the arm that the joints belong to, at these joint positions (rad or m)."""
        if not self.knows(joint_names):
            unknown = [n for n in joint_names if n not in self.arms]
            raise ValueError(f"joints {unknown or '(none)'} are not moving joints of the robot description")
        for name, value in zip(joint_names, positions):
            self.q[self._index_q[name]] = value
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return [self._fixed.get(joint[0]) or self._transforms([joint])[0] for joint in self.arms[joint_names[0]]]


class TransformRecorder:
    """/tf_static and /tf into a bag, from the /robot_description and the joint states recorded in it.

    Once a description arrives, its static transforms go into /tf_static; then every joint state whose
    names are moving joints of the description gives one /tf message with every transform of its arm
    (``SceneTransforms``), at most one per 1/``rate_hz`` of header time per topic (the state
    streams run at 500 Hz; 125 Hz keeps every 4th state and ≥ 100 Hz through short stalls).
    """

    def __init__(self, bag: BagWriter, rate_hz: float):
        self.bag, self.period_ns = bag, int(round(1e9 / rate_hz))
        self.scene: SceneTransforms | None = None
        self.encode = TFEncoder()
        self.last_bin: dict[str, int] = {}
        self.written = 0

    def set_description(self, urdf_xml: str, log_time_ns: int) -> None:
        """ValueError if the description does not load; the transforms then stay off."""
        self.scene = SceneTransforms(urdf_xml)
        for topic in (TF_STATIC_TOPIC, TF_TOPIC):
            self.bag.add_topic(topic, TF_TYPE, [TF_QOS[topic]], definition=tf_definition(), type_hash="")
        self.bag.write(TF_STATIC_TOPIC, self.encode(log_time_ns, self.scene.static_transforms()), log_time_ns)

    def due(self, topic: str, cdr: bytes) -> bool:
        """True once per period of header time on ``topic`` (a joint state's serialized bytes)."""
        if self.scene is None:
            return False
        time_bin = header_stamp_ns(cdr) // self.period_ns
        if self.last_bin.get(topic) == time_bin:
            return False
        self.last_bin[topic] = time_bin
        return True

    def write(self, names, positions, stamp_ns: int, log_time_ns: int) -> bool:
        """Write the arm's /tf; False (nothing written) for joints the description does not have."""
        if self.scene is None or not self.scene.knows(names):
            return False
        self.bag.write(TF_TOPIC, self.encode(stamp_ns, self.scene.arm_transforms(names, positions)), log_time_ns)
        self.written += 1
        return True
