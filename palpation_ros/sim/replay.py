"""The follower replaying a path in lockstep: the arm, the phantom's contact and the skin in one process.

What ``palpation launch replay`` runs as three nodes (follower_arm in replay mode, tactile_sensor,
path_generator's path), stepped together at 1 kHz with no transport, so a replay on any phantom is
deterministic and runs faster than real time. The path goes through the follower node's own
``modes.requested_path`` (phantom frame, orientations kept, surface following as configured) and
``ReplayMode``; the skin is read every ``1 / rate_hz`` as the tactile node does, and each reading is
kept with the pad pose and velocity of that tick: the ``TactileRecord`` ``palpation examine`` reads
from a bag, so ``examination.report.examine_record`` examines the run directly.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.modes import ReplayMode, requested_path
from palpation_ros.control.path_tracking import ReplayConfig, TimedPath
from palpation_ros.examination.record import ReplayRun, TactileRecord
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.follower import FollowerArm
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin
from palpation_ros.topics import PHANTOM_FRAME

TIMESTEP_S = 0.001
SETTLE_S = 0.5  # simulated after the path ends, so its last poses are read too


class ReplayRig:
    """``follower_arm`` (replay mode) and ``tactile_sensor`` of a params file, over ``phantom``;
    ``overrides`` set follower_arm parameters as ``-p`` would (e.g. ``replay_follow_surface``).
    ``run`` replays one path from the ready pose; ``execute`` runs a world-frame path from wherever
    the last one left the pad, as the follower node takes one path after another."""

    def __init__(self, phantom: str | Phantom, params_file=None, seed: int = 0, overrides: dict | None = None):
        sections = read_params_file(params_file)
        shared = node_params(sections, "/**")
        self.config = ReplayConfig.from_params({**node_params(sections, "follower_arm"), **(overrides or {})})
        self.phantom = phantom if isinstance(phantom, Phantom) else Phantom.load(phantom)
        self.pad = Pad(PadConfig.from_params(shared))
        self.arm = FollowerArm(PandaModel(PandaConfig.from_params(shared)), self.phantom, self.pad)
        tactile = TactileConfig.from_params(node_params(sections, "tactile_sensor"))
        self.skin = TactileSkin(self.pad, tactile, seed=seed)
        self.read_every = max(1, round(1.0 / (tactile.rate_hz * TIMESTEP_S)))
        self.skin_shape = (self.pad.config.rows, self.pad.config.cols, 3)
        # The clock and the mode go on from one ``execute`` to the next; ``run`` starts them afresh.
        self.mode: ReplayMode | None = None
        self.tick, self.now_s, self.force_n = 0, 0.0, 0.0

    def close(self) -> None:
        self.arm.sim.close()

    def run(self, positions_m: np.ndarray, period_s: float, progress: bool = False) -> ReplayRun:
        """Replay phantom-frame pad positions (N, 3) ``period_s`` apart from the ready pose, to the end."""
        model = self.arm.sim.model
        self.arm.sim.reset(model.ready_q)
        self.mode, self.tick, self.now_s, self.force_n = ReplayMode(self.config, model.ready_q), 0, 0.0, 0.0
        positions_m = np.asarray(positions_m, float)
        path = requested_path(PHANTOM_FRAME, positions_m, np.zeros((len(positions_m), 4)),
                              np.arange(len(positions_m)) * period_s, 0.0, 0.0, self.config, self.phantom,
                              self.arm.observe().rotation)
        run = self.execute(path, SETTLE_S, progress)
        return dataclasses.replace(run, record=dataclasses.replace(
            run.record, time_s=run.record.time_s - run.record.time_s[0]))

    def execute(self, path: TimedPath, settle_s: float = SETTLE_S, progress: bool = False) -> ReplayRun:
        """Execute a world-frame path from where the pad is now (a path after the last one, on the same
        clock: ``now_s``, the record's times), for its duration and ``settle_s`` more."""
        if self.mode is None:
            self.mode = ReplayMode(self.config, self.arm.sim.model.ready_q)
        mode = self.mode
        state = self.arm.observe()
        replay = mode.start(path, state.position, state.rotation, now_s=self.now_s)
        ticks = int(np.ceil((replay.end_s + settle_s - self.now_s) / TIMESTEP_S))
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=ticks // 1000, unit="sim s", desc=f"replay on {self.phantom.name}")
        times, readings, poses, rotations, velocities, forces, pressing = [], [], [], [], [], [], []
        force, aborted_at = self.force_n, None
        for _ in range(ticks):
            self.tick += 1
            now = self.now_s
            state = self.arm.observe()
            contact = self.arm.apply(state, mode.step(state, force, now, TIMESTEP_S))
            force = float(np.linalg.norm(contact.force_n))  # the follower reads last tick's force
            self.now_s = self.tick * TIMESTEP_S
            if self.tick % self.read_every == 0:
                times.append(now)
                readings.append(self.skin.read(contact))
                poses.append(state.position)
                rotations.append(state.rotation)
                velocities.append(state.twist[:3])
                forces.append(force)
                pressing.append(replay.state == "executing" and path.pressing_at(now - replay.start_s))
            if bar is not None and self.tick % 1000 == 0:
                bar.update(1)
            if replay.state == "aborted":  # the retreat, then the run is over
                aborted_at = now if aborted_at is None else aborted_at
                if now > aborted_at + self.config.replay_retreat_s:
                    break
        if bar is not None:
            bar.close()
        self.force_n = force
        record = TactileRecord(np.asarray(times), np.asarray(readings).reshape(len(times), *self.skin_shape),
                               np.asarray(poses).reshape(-1, 3), np.asarray(rotations).reshape(-1, 3, 3),
                               np.asarray(velocities).reshape(-1, 3), phantom=self.phantom.name)
        return ReplayRun(replay.state, replay.reason, replay.max_force_n, record, np.asarray(forces),
                         np.asarray(pressing, dtype=bool))
