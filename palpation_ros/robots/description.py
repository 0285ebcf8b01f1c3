"""The graph's robot description (URDF, published on /robot_description): both Pandas, the pad, the phantom.

Built from the Panda URDF that pinocchio and PyBullet load (``panda_model.find_panda_urdf``), twice:
every link and joint of one copy is prefixed ``leader/``, of the other ``follower/`` (the prefixes of
the joint states). Both bases sit at the ``world`` origin, as in the simulation: the follower tracks
the leader in the same world frame, so where the two arms part is the tracking error. The fingers,
locked at ``finger_opening_m`` in this project, become fixed joints, so the seven arm joints of each
joint state are the description's only moving joints. Added to it:

- ``tactile_pad``: a thin box the size of the taxel grid, fixed on ``follower/<tool_parent_frame>``
  at ``tool_offset_xyz_m`` (the frame of /tactile/wrench and the taxel images);
- ``phantom``: the phantom's frame at its pose in the world, with a box of its footprint and height;
- ``heart_camera``: the heart-motion points' frame, where its origin lands (the track anchor); the
  points are in mm, so a viewer in metres draws them 1000 × too far apart.

Mesh paths stay ``package://example-robot-data/...`` URIs, which RViz and Foxglove resolve with the
package path set to example-robot-data's share directory (docs/topics.md).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from palpation_ros.phantoms.contact import PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import (FINGER_JOINTS, FOLLOWER_PREFIX, LEADER_PREFIX, TOOL_FRAME,
                                              PandaConfig, find_panda_urdf)
from palpation_ros.topics import HEART_FRAME, PHANTOM_FRAME, WORLD_FRAME

PAD_THICKNESS_M = 0.002


def _xyz(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _prefixed_arm(panda: ET.Element, prefix: str, finger_opening_m: float) -> list[ET.Element]:
    """Copies of the Panda's links and joints with ``prefix`` on every name, fingers fixed."""
    out = []
    for element in panda:
        if element.tag not in ("link", "joint"):
            continue  # materials and the like are referenced by name inside the links
        element = ET.fromstring(ET.tostring(element))
        element.set("name", prefix + element.get("name"))
        if element.tag == "joint":
            for tag in ("parent", "child"):
                element.find(tag).set("link", prefix + element.find(tag).get("link"))
            if element.get("name")[len(prefix):] in FINGER_JOINTS:
                # Locked: the joint's origin moves along its axis by the opening, and it no longer moves.
                origin, axis = element.find("origin"), element.find("axis")
                xyz = np.array(origin.get("xyz", "0 0 0").split(), dtype=float)
                xyz += finger_opening_m * np.array(axis.get("xyz").split(), dtype=float)
                origin.set("xyz", _xyz(xyz))
                element.set("type", "fixed")
                for tag in ("axis", "limit", "mimic", "dynamics", "safety_controller"):
                    for child in element.findall(tag):
                        element.remove(child)
        out.append(element)
    return out


def _fixed_joint(name: str, parent: str, child: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> ET.Element:
    joint = ET.Element("joint", name=name, type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=_xyz(xyz), rpy=_xyz(rpy))
    return joint


def _box_link(name: str, size_m, centre_m, rgba: str) -> ET.Element:
    link = ET.Element("link", name=name)
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz=_xyz(centre_m), rpy="0 0 0")
    ET.SubElement(ET.SubElement(visual, "geometry"), "box", size=_xyz(size_m))
    ET.SubElement(ET.SubElement(visual, "material", name=f"{name}_colour"), "color", rgba=rgba)
    return link


def robot_description(robot: PandaConfig, pad: PadConfig, phantom: Phantom,
                      heart_camera_xyz_m=(0.0, 0.0, 0.0), urdf: Path | None = None) -> str:
    """The URDF text of the whole scene (see the module docstring)."""
    panda = ET.parse(urdf or find_panda_urdf()).getroot()
    scene = ET.Element("robot", name="palpation")
    scene.append(ET.Element("link", name=WORLD_FRAME))
    for prefix in (LEADER_PREFIX, FOLLOWER_PREFIX):
        scene.extend(_prefixed_arm(panda, prefix, robot.finger_opening_m))
        scene.append(_fixed_joint(f"{prefix}base_joint", WORLD_FRAME, f"{prefix}panda_link0"))
    # The pad: z leaves the fingertip, its face at z = 0, so the box lies just behind the face.
    pad_size = (pad.rows * pad.taxel_pitch_m, pad.cols * pad.taxel_pitch_m, PAD_THICKNESS_M)
    scene.append(_box_link(TOOL_FRAME, pad_size, (0.0, 0.0, -PAD_THICKNESS_M / 2), "0.9 0.5 0.1 1"))
    scene.append(_fixed_joint(f"{TOOL_FRAME}_joint", FOLLOWER_PREFIX + robot.tool_parent_frame, TOOL_FRAME,
                              robot.tool_offset_xyz_m))
    height = phantom.top_z_m - phantom.position_m[2]
    scene.append(_box_link(PHANTOM_FRAME, (*phantom.size_m, height), (0.0, 0.0, height / 2), "0.95 0.75 0.7 0.4"))
    scene.append(_fixed_joint(f"{PHANTOM_FRAME}_joint", WORLD_FRAME, PHANTOM_FRAME, phantom.position_m,
                              (0.0, 0.0, phantom.yaw_rad)))
    scene.append(ET.Element("link", name=HEART_FRAME))
    scene.append(_fixed_joint(f"{HEART_FRAME}_joint", WORLD_FRAME, HEART_FRAME, heart_camera_xyz_m))
    ET.indent(scene)
    return ET.tostring(scene, encoding="unicode", xml_declaration=True)
