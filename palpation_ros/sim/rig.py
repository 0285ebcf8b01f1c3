"""The lockstep teleoperation rig: leader, follower, wall, tactile skin and demonstrator in one process.

One ``step()`` is one 1 ms tick of the whole system, in the order the distributed graph runs it
(demonstrator → leader, wall → leader, leader state → follower, follower pad → skin), but with no
transport delay and no thread scheduling, so a run is deterministic for a seed and runs faster than
real time. The nodes of the graph wrap the same parts (``robots/``, ``control/``, ``sensors/``).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.modes import TeleopMode
from palpation_ros.control.teleop import FollowerGains
from palpation_ros.control.wall import VirtualWall, WallConfig
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.follower import FollowerArm
from palpation_ros.robots.leader import LeaderArm, LeaderConfig
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin
from palpation_ros.teleoperators.demonstrator import Demonstrator, DemonstratorConfig, HandImpedance

TIMESTEP_S = 0.001
PARTS = ("demonstrator", "wall", "leader", "follower", "tactile")


@dataclasses.dataclass
class Recording:
    """What the rig saw, one row per tick (``tactile_*``: one row per skin reading)."""

    time_s: list = dataclasses.field(default_factory=list)
    leader_q: list = dataclasses.field(default_factory=list)
    leader_position: list = dataclasses.field(default_factory=list)
    follower_q: list = dataclasses.field(default_factory=list)
    follower_position: list = dataclasses.field(default_factory=list)
    operator_wrench: list = dataclasses.field(default_factory=list)
    feedback_wrench: list = dataclasses.field(default_factory=list)
    wall_active: list = dataclasses.field(default_factory=list)
    contact_wrench: list = dataclasses.field(default_factory=list)
    indentation_m: list = dataclasses.field(default_factory=list)
    phase: list = dataclasses.field(default_factory=list)
    tactile_time_s: list = dataclasses.field(default_factory=list)
    tactile: list = dataclasses.field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}


class TeleopRig:
    """The whole teleoperation system stepped together at 1 kHz.

    ``phantom``, ``program`` and ``seed`` override the params file's values, and ``overrides`` any
    other parameter; ``gui`` opens PyBullet's viewer on the follower's world (the one with the phantom).
    """

    def __init__(self, phantom: str | None = None, params_file: str | Path | None = None, seed: int | None = None,
                 program: str | None = None, gui: bool = False, overrides: dict[str, dict] | None = None):
        sections = read_params_file(params_file)
        # Overrides work like `--ros-args -p`: {node: {parameter: value}} on top of the params file.
        for node, values in (overrides or {}).items():
            sections.setdefault(node, {}).update(values)
        for node, name, value in (("/**", "phantom", phantom), ("demonstrator", "seed", seed),
                                  ("demonstrator", "program", program)):
            if value is not None:
                sections.setdefault(node, {})[name] = value
        shared = node_params(sections, "/**")
        self.phantom = Phantom.load(phantom or shared.get("phantom", "silicone_block"))
        robot = PandaConfig.from_params(shared)
        pad_config = PadConfig.from_params(shared)
        model = PandaModel(robot)  # both arms are this robot: one model, a pinocchio data for each user
        self.leader = LeaderArm(model, LeaderConfig.from_params(node_params(sections, "leader_arm")))
        self.follower = FollowerArm(model.with_own_data(), self.phantom, Pad(pad_config), gui=gui)
        self.teleop = TeleopMode(FollowerGains.from_params(node_params(sections, "follower_arm")),
                                 pad_height_m=model.with_own_data().pad_height_m)
        self.contact_force_n = 0.0  # the last tick's, as the follower node has it
        points, normals = self.phantom.surface_cloud()
        self.wall = VirtualWall(points, normals, WallConfig.from_params(node_params(sections, "wall_model")))
        tactile = TactileConfig.from_params(node_params(sections, "tactile_sensor"))
        demo_config = DemonstratorConfig.from_params(node_params(sections, "demonstrator"))
        self.skin = TactileSkin(self.follower.pad, tactile, seed=demo_config.seed)
        self.tactile_every = max(1, round(1.0 / (tactile.rate_hz * TIMESTEP_S)))
        self.leader_state = self.leader.observe()
        self.follower_state = self.follower.observe()
        self.demonstrator = Demonstrator(demo_config, self.phantom, self.leader_state.position,
                                         self.follower.pad.size_m, HandImpedance.from_params(shared))
        self.tick = 0
        self.part_seconds = dict.fromkeys(PARTS, 0.0)
        self.recording = Recording()

    @property
    def time_s(self) -> float:
        return self.tick * TIMESTEP_S

    def step(self, record: bool = True) -> None:
        clock = time.perf_counter
        t0 = clock()
        leader, follower = self.leader_state, self.follower_state
        hand = self.demonstrator.target(self.time_s)
        operator = self.demonstrator.wrench(hand, leader.position, leader.rotation, leader.twist)
        t1 = clock()
        feedback = self.wall.wrench(leader.position, leader.rotation)
        t2 = clock()
        self.leader.step(leader, operator, feedback.wrench)
        t3 = clock()
        # In lockstep the leader's state is always fresh (age 0): the follower never holds.
        torque = self.teleop.step(follower, leader.q, leader.dq, 0.0, self.time_s, self.contact_force_n)
        contact = self.follower.apply(follower, torque)
        self.contact_force_n = float(np.linalg.norm(contact.force_n))
        t4 = clock()
        self.tick += 1
        if self.tick % self.tactile_every == 0:
            taxels = self.skin.read(contact)
            if record:
                self.recording.tactile_time_s.append(self.time_s)
                self.recording.tactile.append(taxels)
        t5 = clock()
        if record:
            r = self.recording
            r.time_s.append(self.time_s)
            r.leader_q.append(leader.q)
            r.leader_position.append(leader.position)
            r.follower_q.append(follower.q)
            r.follower_position.append(follower.position)
            r.operator_wrench.append(operator)
            r.feedback_wrench.append(feedback.wrench)
            r.wall_active.append(feedback.active)
            r.contact_wrench.append(contact.wrench)
            r.indentation_m.append(contact.indentation_m)
            r.phase.append(hand.phase)
        self.leader_state = self.leader.observe()
        self.follower_state = self.follower.observe()
        t6 = clock()
        for part, seconds in zip(PARTS, (t1 - t0, t2 - t1, t3 - t2 + (t6 - t5) / 2, t4 - t3 + (t6 - t5) / 2,
                                         t5 - t4)):
            self.part_seconds[part] += seconds

    def run(self, duration_s: float | None = None, record: bool = True, progress: bool = False,
            realtime: bool = False) -> Recording:
        """Step for ``duration_s`` (default: until the demonstration ends); ``realtime`` paces a viewer."""
        duration_s = self.demonstrator.duration_s if duration_s is None else duration_s
        if not np.isfinite(duration_s):
            raise ValueError("the free_space program never ends: give a duration")
        steps = int(round(duration_s / TIMESTEP_S))
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=round(duration_s, 1), unit="sim s", desc=f"rig on {self.phantom.name}")
        start = time.perf_counter()
        for i in range(steps):
            self.step(record)
            if bar is not None and (i + 1) % 100 == 0:
                bar.update(0.1)
            if realtime:
                time.sleep(max(0.0, start + (i + 1) * TIMESTEP_S - time.perf_counter()))
        if bar is not None:
            bar.close()
        return self.recording

    def close(self) -> None:
        self.leader.sim.close()
        self.follower.sim.close()
