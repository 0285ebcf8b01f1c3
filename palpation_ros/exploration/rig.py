"""Simulated point palpation (seed 002) by the follower Panda, in process, and dataset generation.

``PalpationRig`` is the follower's world on a lighter path: the torque-controlled Panda (``ArmSim``,
gravity compensation included) and the phantom's elastic contact applied through the pad Jacobian,
exactly as ``FollowerArm`` does, but with no leader, no wall, no visual meshes and no depth camera.
It executes a palpation with the follower's own replay mode (``control/modes.ReplayMode``): the
palpation's timed path (``plan.py``) with its force ceiling (a stiffer site is pressed less deep) and
its abort and retreat above the force limit, with the follower's replay parameters (``follower_arm``
in the params file).

One palpation of a site: the arm is placed by inverse kinematics at the path's pose 0, above the
site (the travel between sites is not simulated: it is the replay's approach), then follows the path
(descent, settle, the action) while the skin is read at the path's sample times, and stops at the last
one (the final retreat changes no reading). A palpation whose force exceeded the limit is flagged
``aborted``; its remaining samples are the abort's retreat's.
The placement jitter and the skin's noise are drawn from (seed, action, class, sample), and every
palpation starts from the same joint posture, so a dataset is the same whatever the number of worker
processes (``tests/test_exploration.py`` checks it).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.modes import ReplayMode
from palpation_ros.control.path_tracking import MIN_APPROACH_S, ReplayConfig
from palpation_ros.exploration.actions import ExplorerConfig
from palpation_ros.exploration.dataset import PalpationDataset
from palpation_ros.exploration.plan import palpation_rng, plan_palpation, skin_rng
from palpation_ros.exploration.session import palpation_tasks
from palpation_ros.phantoms.contact import Pad, PadConfig, contact_patch
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.arm_sim import ArmSim
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin

CHANNELS = {"normal": 0, "shear_x": 1, "shear_y": 2}
FOLLOWER = "follower_arm"


@dataclasses.dataclass
class Palpation:
    tactile: np.ndarray        # (T, rows, cols, 3) readings at the sample times
    max_force_n: float
    aborted: bool
    sim_s: float
    wall_s: float


class PalpationRig:
    def __init__(self, phantom: str | Phantom, config: ExplorerConfig | None = None, params_file=None, seed: int = 0):
        self.config = config or ExplorerConfig.load()
        sections = read_params_file(params_file)
        shared = node_params(sections, "/**")
        self.replay = ReplayConfig.from_params(node_params(sections, FOLLOWER))
        self.phantom = phantom if isinstance(phantom, Phantom) else Phantom.load(phantom)
        self.model = PandaModel(PandaConfig.from_params(shared))
        self.pad = Pad(PadConfig.from_params(shared))
        tactile = TactileConfig.from_params(node_params(sections, "tactile_sensor"))
        self.skin = TactileSkin(self.pad, tactile, seed=seed)
        self.sim = ArmSim(self.model, timestep_s=self.config.timestep_s)
        _, self.down = self.model.tool_pose(self.model.ready_q)  # pad axes pointing down at the ready pose
        self.seed = seed
        self.sim_seconds = 0.0
        self.wall_seconds = 0.0

    def close(self):
        self.sim.close()

    def sites(self, label: str):
        found = [s for s in self.phantom.sites if s.label == label]
        if not found:
            raise ValueError(f"phantom '{self.phantom.name}' has no site labelled '{label}'; it has "
                             f"{sorted({s.label for s in self.phantom.sites})}")
        return found

    def palpate(self, site, params, rng: np.random.Generator | None = None) -> Palpation:
        """One palpation of ``site`` (a phantom Site) with action ``params`` (6,)."""
        cfg = self.config
        wall0 = time.perf_counter()
        plan = plan_palpation(self.phantom, site, params, cfg, self.down, rng or np.random.default_rng())
        path = plan.timed_path(cfg.path_period_s)
        p0, r0 = path.pose(0.0)
        # Always from the ready pose, not from the last palpation's joints: the arm is redundant, and the
        # null-space posture a chain of solutions drifts to depends on which palpations one worker did
        # before (readings then differed by 0.03 % between --workers 1 and 2).
        self.sim.reset(self.model.inverse_kinematics(p0, r0, self.model.ready_q))
        # Placed at pose 0 as if the replay's approach had just ended: the path starts at t = 0.
        mode = ReplayMode(self.replay, self.model.ready_q)
        replay = mode.start(path, p0, r0, now_s=-MIN_APPROACH_S)
        dt = cfg.timestep_s
        sample_ticks = np.round(plan.sample_times_s / dt).astype(int)
        ticks = int(sample_ticks[-1]) + 1  # the retreat after the last sample is the graph's concern only
        readings = []
        force = max_force = 0.0
        for tick in range(ticks):
            state = self.sim.observe()
            tau = mode.step(state, force, tick * dt, dt)  # last tick's force, as the follower does
            contact = contact_patch(self.phantom, self.pad, state.position, state.rotation,
                                    state.twist[:3], state.twist[3:])
            force = float(np.linalg.norm(contact.force_n))
            max_force = max(max_force, force)
            self.sim.step(state, tau, state.jacobian.T @ contact.wrench)
            while len(readings) < len(sample_ticks) and tick == sample_ticks[len(readings)]:
                readings.append(self.skin.read(contact))
        sim_s = ticks * dt
        wall_s = time.perf_counter() - wall0
        self.sim_seconds += sim_s
        self.wall_seconds += wall_s
        return Palpation(np.array(readings), max_force, replay.state == "aborted", sim_s, wall_s)


def select_channel(tactile: np.ndarray, channel: str) -> np.ndarray:
    """(T, rows, cols, 3) → (T, K): one channel, or all three (K = 3·taxels)."""
    T = tactile.shape[0]
    if channel == "all":
        return tactile.reshape(T, -1)
    return tactile[..., CHANNELS[channel]].reshape(T, -1)


# -- dataset generation (optionally over several processes) ------------------------------------------------
_WORKER: dict = {}


def _worker_init(phantom, config, params_file, seed):
    _WORKER["rig"] = PalpationRig(phantom, config, params_file, seed)


def _run_task(task):
    a, params, ci, label, j, seed = task
    rig: PalpationRig = _WORKER["rig"]
    sites = rig.sites(label)
    rig.skin.rng = skin_rng(seed, a, ci, j)  # the skin's noise, same whatever the worker
    result = rig.palpate(sites[j % len(sites)], params, palpation_rng(seed, a, ci, j))
    return (a, ci, j), select_channel(result.tactile, rig.config.channel), result.max_force_n, result.aborted, \
        result.sim_s, result.wall_s, j % len(sites)


def generate_dataset(phantom: str, actions: np.ndarray, classes, samples: int, config: ExplorerConfig,
                     action_ids=None, workers: int = 1, seed: int = 0, params_file=None, progress: bool = True):
    """Palpate every (action, class) ``samples`` times; returns (PalpationDataset, stats dict)."""
    action_ids = list(range(len(actions))) if action_ids is None else list(action_ids)
    probe = Phantom.load(phantom)
    tasks = [(t.action, actions[t.action], t.class_index, t.label, t.sample, seed)
             for t in palpation_tasks(probe, classes, action_ids, samples)]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), unit="palpation", desc=f"palpating {probe.name}")
    out = {}
    wall0 = time.perf_counter()
    if workers > 1:
        import multiprocessing as mp
        ctx = mp.get_context("fork")
        with ctx.Pool(workers, initializer=_worker_init, initargs=(phantom, config, params_file, seed)) as pool:
            for item in pool.imap_unordered(_run_task, tasks, chunksize=4):
                out[item[0]] = item
                if bar is not None:
                    bar.update(1)
    else:
        _worker_init(phantom, config, params_file, seed)
        try:
            for task in tasks:
                item = _run_task(task)
                out[item[0]] = item
                if bar is not None:
                    bar.update(1)
        finally:
            _WORKER.pop("rig").close()
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - wall0
    rows = [out[(t[0], t[2], t[4])] for t in tasks]
    X = np.array([r[1] for r in rows], dtype=float)
    ds = PalpationDataset(X, np.array([t[0] for t in tasks], dtype=np.int64), np.array([t[3] for t in tasks]),
                          np.asarray(actions, float),
                          extras={"max_force_n": np.array([r[2] for r in rows]),
                                  "aborted": np.array([r[3] for r in rows]),
                                  "site": np.array([r[6] for r in rows])})
    sim_s = float(sum(r[4] for r in rows))
    busy = float(sum(r[5] for r in rows))
    stats = {"palpations": len(tasks), "workers": workers, "wall_s": wall, "sim_s": sim_s,
             "realtime_factor_per_process": sim_s / busy if busy else float("nan"),
             "realtime_factor": sim_s / wall if wall else float("nan"),
             "aborted": int(sum(r[3] for r in rows)), "max_force_n": float(max(r[2] for r in rows)),
             "seconds_per_palpation": wall / len(tasks)}
    return ds, stats
