"""Simulated point palpation (seed 002) by the follower Panda, in process, and dataset generation.

``PalpationRig`` is the follower's world on a lighter path: the torque-controlled Panda (``ArmSim``,
gravity compensation included) and the phantom's elastic contact applied through the pad Jacobian,
exactly as ``FollowerArm`` does, but with no leader, no wall, no visual meshes and no depth camera.
A Cartesian (operational-space) PD through the pad Jacobian tracks the palpation:

    τ = Jᵀ [K_p (p_d − p) + K_d (v_d − v);  K_r log(R_d Rᵀ) + D_r (ω_d − ω)] + N (K_q (q₀ − q) − D_q q̇)

with N the null-space projector of J, so the arm's redundancy holds its start posture.

One palpation of a site: the arm is placed (by inverse kinematics, the travel between sites is not
simulated) ``approach_height_m`` above the site with the action's start orientation, descends in
``approach_s`` to the start pose (``press_depth_m`` below the surface), settles ``settle_s``, runs
the action for ``duration_s`` while the skin is sampled ``time_samples`` times evenly over it
(``np.linspace(0, duration, T)``), and retreats ``retreat_height_m`` above the surface in ``retreat_s``.
Safety: if the contact force exceeds ``force_limit_n`` the action is aborted at once and the arm
retreats; the palpation is flagged ``aborted`` (its remaining tactile samples are the retreat's).

Placement repeatability: each palpation's site is offset by N(0, site_jitter_m) in x and y and its start
depth by N(0, depth_jitter_m), drawn from (seed, action, class, sample), so a dataset is the same
whatever the number of worker processes.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pinocchio as pin

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.cartesian import CartesianGains, cartesian_tracking_torque
from palpation_ros.exploration.actions import ExplorerConfig, trajectory
from palpation_ros.exploration.dataset import PalpationDataset
from palpation_ros.phantoms.contact import Pad, PadConfig, contact_patch
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.arm_sim import ArmSim
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin

CHANNELS = {"normal": 0, "shear_x": 1, "shear_y": 2}


@dataclasses.dataclass
class Palpation:
    tactile: np.ndarray        # (T, rows, cols, 3) readings at the sample times
    max_force_n: float
    aborted: bool
    sim_s: float
    wall_s: float


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _smooth(u):
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)  # minimum-jerk profile 0 → 1


class PalpationRig:
    def __init__(self, phantom: str | Phantom, config: ExplorerConfig | None = None, params_file=None, seed: int = 0):
        self.config = config or ExplorerConfig.load()
        shared = node_params(read_params_file(params_file), "/**")
        self.phantom = phantom if isinstance(phantom, Phantom) else Phantom.load(phantom)
        self.model = PandaModel(PandaConfig.from_params(shared))
        self.pad = Pad(PadConfig.from_params(shared))
        tactile = TactileConfig.from_params(node_params(read_params_file(params_file), "tactile_sensor"))
        self.skin = TactileSkin(self.pad, tactile, seed=seed)
        self.sim = ArmSim(self.model, timestep_s=self.config.timestep_s)
        _, self.down = self.model.tool_pose(self.model.ready_q)  # pad axes pointing down at the ready pose
        self.seed = seed
        self.sim_seconds = 0.0
        self.wall_seconds = 0.0
        self._ik_seed = self.model.ready_q.copy()

    def close(self):
        self.sim.close()

    def sites(self, label: str):
        found = [s for s in self.phantom.sites if s.label == label]
        if not found:
            raise ValueError(f"phantom '{self.phantom.name}' has no site labelled '{label}'; it has "
                             f"{sorted({s.label for s in self.phantom.sites})}")
        return found

    def _pose(self, params, t, surface, press):
        rx, ry, dz = trajectory(params, t)[0]
        position = surface - np.array([0.0, 0.0, press + dz])
        return position, self.down @ _rot_x(rx) @ _rot_y(ry)

    def palpate(self, site, params, rng: np.random.Generator | None = None) -> Palpation:
        """One palpation of ``site`` (a phantom Site) with action ``params`` (6,)."""
        cfg = self.config
        rng = rng or np.random.default_rng()
        wall0 = time.perf_counter()
        jitter = rng.normal(0.0, cfg.site_jitter_m, 2)
        press = cfg.press_depth_m + rng.normal(0.0, cfg.depth_jitter_m)
        site_xy = self.phantom.to_world(np.r_[site.xy_m, 0.0])[:2] + jitter
        surface = np.r_[site_xy, self.phantom.surface_height_world(site_xy)[0]]
        p_start, r_start = self._pose(params, 0.0, surface, press)
        above = surface + [0.0, 0.0, cfg.approach_height_m]
        q0 = self.model.inverse_kinematics(above, r_start, self._ik_seed)
        self._ik_seed = q0
        self.sim.reset(q0)
        dt = cfg.timestep_s
        n_approach = int(round((cfg.approach_s + cfg.settle_s) / dt))
        n_action = int(round(cfg.duration_s / dt))
        n_retreat = int(round(cfg.retreat_s / dt))
        sample_ticks = sorted(np.round(np.linspace(0, n_action, cfg.time_samples)).astype(int).tolist())
        readings = []
        gains = CartesianGains(cfg.kp_linear_n_per_m, cfg.kd_linear_ns_per_m, cfg.kp_angular_nm_per_rad,
                               cfg.kd_angular_nms_per_rad, cfg.kp_nullspace_nm_per_rad, cfg.kd_nullspace_nms_per_rad)
        max_force, aborted = 0.0, False
        retreat_from = None
        total = n_approach + n_action + n_retreat
        next_sample = 0
        prev_target = None
        tick = 0
        while tick < total:
            # -- the target pose of this tick
            if tick < n_approach and not aborted:
                u = _smooth(tick * dt / cfg.approach_s)
                p_d, r_d = above + u * (p_start - above), r_start
            elif tick < n_approach + n_action and not aborted:
                p_d, r_d = self._pose(params, (tick - n_approach) * dt, surface, press)
            else:
                if retreat_from is None:
                    retreat_from = (tick, prev_target[0].copy(), prev_target[1])
                t0, p0, r0 = retreat_from
                u = _smooth((tick - t0) * dt / cfg.retreat_s)
                p_d = p0 + u * (surface + [0.0, 0.0, cfg.retreat_height_m] - p0)
                r_d = r0
            if prev_target is None:
                v_d, w_d = np.zeros(3), np.zeros(3)
            else:
                v_d = (p_d - prev_target[0]) / dt
                w_d = pin.log3(r_d @ prev_target[1].T) / dt
            prev_target = (p_d, r_d)
            # -- operational-space PD + null-space posture, contact through the pad Jacobian
            state = self.sim.observe()
            contact = contact_patch(self.phantom, self.pad, state.position, state.rotation,
                                    state.twist[:3], state.twist[3:])
            force = float(np.linalg.norm(contact.force_n))
            max_force = max(max_force, force)
            if force > cfg.force_limit_n and not aborted and retreat_from is None:
                # Abort (approach or action): retreat at once from where the pad is, and keep the skin
                # sampled at the action's sample times through the retreat.
                aborted = True
                retreat_from = (tick, state.position.copy(), state.rotation.copy())
                total = max(tick + n_retreat, n_approach + n_action)
                t0, p0, r0 = retreat_from
                u = _smooth((tick - t0) * dt / cfg.retreat_s)
                p_d, r_d = p0 + u * (surface + [0.0, 0.0, cfg.retreat_height_m] - p0), r0
                v_d, w_d = np.zeros(3), np.zeros(3)
                prev_target = (p_d, r_d)
            tau = cartesian_tracking_torque(state, p_d, v_d, r_d, w_d, q0, gains)
            self.sim.step(state, tau, state.jacobian.T @ contact.wrench)
            # -- the skin, sampled over the action's 3 s (and through an abort's retreat)
            k = tick - n_approach
            if 0 <= k and next_sample < len(sample_ticks) and k == sample_ticks[next_sample]:
                readings.append(self.skin.read(contact))
                next_sample += 1
            tick += 1
        while len(readings) < cfg.time_samples:  # an abort that ended before the last sample time
            readings.append(np.zeros(self.skin.shape))
        sim_s = total * dt
        wall_s = time.perf_counter() - wall0
        self.sim_seconds += sim_s
        self.wall_seconds += wall_s
        return Palpation(np.array(readings), max_force, aborted, sim_s, wall_s)


def select_channel(tactile: np.ndarray, channel: str) -> np.ndarray:
    """(T, rows, cols, 3) → (T, K): one channel, or all three (K = 3·taxels)."""
    T = tactile.shape[0]
    if channel == "all":
        return tactile.reshape(T, -1)
    return tactile[..., CHANNELS[channel]].reshape(T, -1)


# -- dataset generation (optionally over several processes) ------------------------------------------------
_WORKER: dict = {}


def _task_rng(seed, action, class_index, sample):
    return np.random.default_rng([seed, action, class_index, sample, 2])


def _worker_init(phantom, config, params_file, seed):
    _WORKER["rig"] = PalpationRig(phantom, config, params_file, seed)


def _run_task(task):
    a, params, ci, label, j, seed = task
    rig: PalpationRig = _WORKER["rig"]
    sites = rig.sites(label)
    rig.skin.rng = _task_rng(seed, a, ci, j + 10_000)  # the skin's noise, same whatever the worker
    result = rig.palpate(sites[j % len(sites)], params, _task_rng(seed, a, ci, j))
    return (a, ci, j), select_channel(result.tactile, rig.config.channel), result.max_force_n, result.aborted, \
        result.sim_s, result.wall_s, j % len(sites)


def generate_dataset(phantom: str, actions: np.ndarray, classes, samples: int, config: ExplorerConfig,
                     action_ids=None, workers: int = 1, seed: int = 0, params_file=None, progress: bool = True):
    """Palpate every (action, class) ``samples`` times; returns (PalpationDataset, stats dict)."""
    action_ids = list(range(len(actions))) if action_ids is None else list(action_ids)
    tasks = [(a, actions[a], ci, c, j, seed) for a in action_ids for ci, c in enumerate(classes)
             for j in range(samples)]
    probe = Phantom.load(phantom)
    for c in classes:
        if not any(s.label == c for s in probe.sites):
            raise ValueError(f"phantom '{probe.name}' has no site labelled '{c}'; it has "
                             f"{sorted({s.label for s in probe.sites})}")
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
