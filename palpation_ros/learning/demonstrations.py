"""Scripted demonstrations on the lockstep rig, each written as a rosbag2 MCAP bag like the graph records.

One demonstration is one seed of the ``palpation`` program (2.5–3 min on the silicone block). The bag
holds the graph's topics and types (``palpation_ros/topics.py`` TOPICS): the arm states and wrenches every
``state_every_ticks`` ticks (500 Hz), the skin at its own rate (100 Hz) and the phantom cloud once,
stamped on a bag clock that starts at ``start_time_s``, with the scene's /robot_description and the
/tf_static and /tf the graph's recorder derives from it. The bag's ``custom_data`` names the phantom
(``phantom``), the demonstrator seed and the program, which the dataset reads back.

The messages are encoded from plain dicts with mcap-ros2-support's CDR encoder and the full message
definitions the bag embeds, so this module needs no rclpy.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from palpation_ros.bags.msgdefs import message_definition
from palpation_ros.bags.writer import BagWriter
from palpation_ros.config import config_dir, from_params, node_params, read_params_file
from palpation_ros.geometry import quaternion_from_matrix
from palpation_ros.robots.description import robot_description
from palpation_ros.robots.panda_model import FOLLOWER_JOINTS, LEADER_JOINTS, TOOL_FRAME
from palpation_ros.robots.transforms import TransformRecorder
from palpation_ros.sensors.point_cloud import encode_cloud
from palpation_ros.sensors.taxels import FORCES_TOPIC, IMAGE_TOPIC, image_fields
from palpation_ros.topics import QOS, TOPICS, WORLD_FRAME

LEARNING_PARAMS = "learning.yaml"
TF_RATE_HZ = 125.0  # the recorder's default tf_rate_hz


def learning_params(path: str | Path | None = None) -> dict[str, dict]:
    """The sections of ``config/learning.yaml`` (or of ``path``)."""
    return read_params_file(path if path is not None else config_dir() / LEARNING_PARAMS)


@dataclasses.dataclass(frozen=True)
class DemonstrationConfig:
    """The ``demonstrations`` section of config/learning.yaml."""

    state_every_ticks: int = 2
    start_time_s: float = 1.7e9

    def __post_init__(self):
        if self.state_every_ticks < 1:
            raise ValueError(f"DemonstrationConfig: state_every_ticks must be >= 1, got {self.state_every_ticks}")

    @classmethod
    def from_params(cls, params: dict) -> "DemonstrationConfig":
        return from_params(cls, params, "demonstrations parameters")

    @classmethod
    def load(cls, path: str | Path | None = None) -> "DemonstrationConfig":
        return cls.from_params(node_params(learning_params(path), "demonstrations"))


class _Encoders:
    """CDR encoders for the graph's message types, built once from their definitions."""

    def __init__(self):
        from mcap_ros2._dynamic import serialize_dynamic

        self._by_type = {}
        for type_name, _qos in TOPICS.values():
            self._by_type[type_name] = serialize_dynamic(type_name, message_definition(type_name))[type_name]

    def __call__(self, type_name: str, message: dict) -> bytes:
        return bytes(self._by_type[type_name](message))


def _header(t_ns: int, frame_id: str = "") -> dict:
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def _pose(t_ns: int, position: np.ndarray, rotation: np.ndarray) -> dict:
    q = quaternion_from_matrix(rotation)
    return {"header": _header(t_ns, WORLD_FRAME), "pose": {
        "position": dict(zip("xyz", map(float, position))), "orientation": dict(zip("xyzw", map(float, q)))}}


def _wrench(t_ns: int, wrench: np.ndarray, frame_id: str = WORLD_FRAME) -> dict:
    w = [float(v) for v in wrench]
    return {"header": _header(t_ns, frame_id),
            "wrench": {"force": dict(zip("xyz", w[:3])), "torque": dict(zip("xyz", w[3:6]))}}


def _joints(t_ns: int, names: tuple[str, ...], q: np.ndarray, dq: np.ndarray, effort: np.ndarray) -> dict:
    return {"header": _header(t_ns), "name": list(names), "position": [float(v) for v in q],
            "velocity": [float(v) for v in dq], "effort": [float(v) for v in effort]}


def _taxel_image(t_ns: int, readings: np.ndarray) -> dict:
    return {"header": _header(t_ns, TOOL_FRAME), **image_fields(readings)}


def _cloud(t_ns: int, points: np.ndarray, normals: np.ndarray) -> dict:
    fields, point_step, data = encode_cloud(points, normals)
    return {"header": _header(t_ns, WORLD_FRAME), "height": 1, "width": len(points),
            "fields": [f._asdict() for f in fields], "is_bigendian": False, "point_step": point_step,
            "row_step": point_step * len(points), "data": data, "is_dense": True}


def record_demonstration(out: str | Path, phantom: str = "silicone_block", seed: int = 0,
                         duration_s: float | None = None, config: DemonstrationConfig | None = None,
                         params_file: str | Path | None = None, progress=None) -> Path:
    """Run one scripted demonstration on the rig and write it as the bag directory ``out``.

    ``duration_s`` shortens the demonstration (default: the whole program); ``progress`` is called
    with the simulated seconds done, every simulated second.
    """
    from palpation_ros.sim.rig import TIMESTEP_S, TeleopRig

    config = config or DemonstrationConfig.load()
    rig = TeleopRig(phantom=phantom, params_file=params_file, seed=seed, program="palpation")
    try:
        total_s = rig.demonstrator.duration_s if duration_s is None else min(duration_s, rig.demonstrator.duration_s)
        steps = int(round(total_s / TIMESTEP_S))
        encode = _Encoders()
        start_ns = int(round(config.start_time_s * 1e9))
        custom = {"phantom": rig.phantom.name, "demonstrator_seed": str(seed), "program": "palpation"}
        with BagWriter(out, custom_data=custom) as bag:
            for topic, (type_name, qos) in TOPICS.items():
                bag.add_topic(topic, type_name, [QOS[qos]])

            # As the graph's recorder does: /tf for every state, at most TF_RATE_HZ per arm.
            transforms = TransformRecorder(bag, TF_RATE_HZ)

            def write(topic: str, message: dict, t_ns: int) -> None:
                data = encode(TOPICS[topic][0], message)
                bag.write(topic, data, t_ns)
                if topic.endswith("/joint_states") and transforms.due(topic, data):
                    transforms.write(message["name"], message["position"], t_ns, t_ns)

            description = robot_description(rig.follower.sim.model.config, rig.follower.pad.config, rig.phantom)
            write("/robot_description", {"data": description}, start_ns)
            transforms.set_description(description, start_ns)
            points, normals = rig.phantom.surface_cloud()
            write("/phantom/points", _cloud(start_ns, points, normals), start_ns)
            recording = rig.recording
            for i in range(steps):
                rig.step(record=True)
                t_ns = start_ns + int(round(rig.time_s * 1e9))
                if recording.tactile:
                    readings = recording.tactile[-1]
                    write(IMAGE_TOPIC, _taxel_image(t_ns, readings[..., 0]), t_ns)
                    write(FORCES_TOPIC, _taxel_image(t_ns, readings), t_ns)
                    total = np.concatenate([rig.skin.total_force(readings), np.zeros(3)])
                    write("/tactile/wrench", _wrench(t_ns, total, TOOL_FRAME), t_ns)
                if rig.tick % config.state_every_ticks == 0:
                    leader, follower = rig.leader_state, rig.follower_state
                    write("/leader/operator_wrench", _wrench(t_ns, recording.operator_wrench[-1]), t_ns)
                    write("/leader/feedback_wrench", _wrench(t_ns, recording.feedback_wrench[-1]), t_ns)
                    write("/leader/joint_states", _joints(t_ns, LEADER_JOINTS, leader.q, leader.dq,
                                                          rig.leader.sim.last_motor_torque), t_ns)
                    write("/leader/ee_pose", _pose(t_ns, leader.position, leader.rotation), t_ns)
                    write("/follower/joint_states", _joints(t_ns, FOLLOWER_JOINTS, follower.q, follower.dq,
                                                            rig.follower.sim.last_motor_torque), t_ns)
                    write("/follower/ee_pose", _pose(t_ns, follower.position, follower.rotation), t_ns)
                    write("/follower/contact_wrench", _wrench(t_ns, recording.contact_wrench[-1]), t_ns)
                # Only the latest tick is needed: keep the rig's recording from growing.
                for field in dataclasses.fields(recording):
                    getattr(recording, field.name).clear()
                if progress is not None and (i + 1) % 1000 == 0:
                    progress(1.0)
    finally:
        rig.close()
    return Path(out)


def demonstration_seeds(count: int, seed: int = 0) -> list[int]:
    """The demonstrator seeds of a set: ``seed``, ``seed + 1``, ... (one per demonstration)."""
    if count < 1:
        raise ValueError(f"the number of demonstrations must be >= 1, got {count}")
    return [seed + i for i in range(count)]


def demonstration_name(seed: int) -> str:
    return f"demo_{seed:03d}"
