"""Closed-loop compensation in one process (seed §4.5): the simulated follower's pad tracks the POI.

The POI (mm, camera frame) is mapped into the follower's workspace: its training mean sits at the ready
pad pose (config/teleop.yaml) plus ``track_offset_above_ready_m``, axes kept, mm → m. The chain per
heart sample k (25 Hz):

  sensing delay τ_s → the predictor (streaming, its own measured inference time) → a command path →
  the actuation delay τ_a of a real arm (a pure delay line on the 1 kHz command) → the Cartesian PD
  (``palpation_ros/control/cartesian.py``) on the torque-controlled PyBullet Panda (``ArmSim``), 1 kHz.

The command at controller time τ is the POI expected when the arm acts on it, τ + τ_a: without
prediction, the newest delivered measurement (held); with a model, its prediction path from the newest
delivered sample k, read at the fractional horizon (τ + τ_a − t_k)/Δt by linear interpolation between
integer steps (§4.4.2), which also resamples the 25 Hz predictions to the 1 kHz loop. Its slope is the
velocity feedforward. Tracking error: the pad against the true POI at the same instant, over the test
samples (after training on the first ``train_samples``).
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from palpation_ros.heart.config import PredictorConfig, TrackConfig
from palpation_ros.heart.data import HeartSeries, require_length
from palpation_ros.heart.evaluate import model_inputs
from palpation_ros.heart.latency import LatencyBudget
from palpation_ros.heart.training import train
from palpation_ros.heart.streaming import Sample, StreamingPredictor
from palpation_ros.heart.track import DelayLine, PoiMapping

SETTLE_S = 1.0  # the arm runs this long before the test part starts, starting on the target


def prediction_paths(series: HeartSeries, kind: str, cfg: PredictorConfig, max_horizon: int, seed: int):
    """Train on the first N samples and stream every sample through the predictor: (K × H × 3 or NaN, stats)."""
    x = model_inputs(series, kind, cfg)
    model = train(kind, x[:cfg.train_samples], cfg, max_horizon, seed=seed)
    predictor = StreamingPredictor(model, series.dt_s, max_horizon, cfg.max_gap_fill_steps)
    paths = np.full((series.n, max_horizon, 3), np.nan)
    for k in range(series.n):
        pred = predictor.update(Sample(series.t_s[k], x[k, :3], x[k, 3:] if x.shape[1] > 3 else None))
        if pred.valid:
            paths[k] = pred.steps_mm
    return paths, predictor.stats


def run_arm(series: HeartSeries, paths: np.ndarray | None, sensing_s: float, inference_s: float, actuation_s: float,
            track: TrackConfig, start_s: float, test_start_s: float, to_world: Callable[[np.ndarray], np.ndarray], arm, q_start,
            rotation, delay_free: bool = False) -> dict:
    """Run the 1 kHz loop from ``start_s`` to the end of the series; errors in mm from the test start."""
    from palpation_ros.control.cartesian import cartesian_tracking_torque

    dt, tick = series.dt_s, arm.timestep_s
    t0 = series.t_s[0]
    end_s = series.t_s[-1]
    n_ticks = int(round((end_s - start_s) / tick))
    world = to_world(series.poi_mm)
    arm.reset(q_start)

    def command(tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(position m, velocity m/s) commanded at controller time tau, for time tau + actuation_s."""
        if delay_free:  # the ideal: the arm is told where the POI is now, with no delay anywhere
            return true_poi(tau), true_vel(tau)
        k = int(math.floor((tau - sensing_s - inference_s - t0) / dt + 1e-9))
        k = min(max(k, 0), series.n - 1)
        if paths is None or not np.isfinite(paths[k]).all():
            return world[k], np.zeros(3)
        look = (tau + actuation_s - series.t_s[k]) / dt
        path = np.vstack([world[k][None], to_world(paths[k])])
        look = min(max(look, 0.0), len(path) - 1.0)
        lo = min(int(math.floor(look)), len(path) - 2)
        frac = look - lo
        return (1 - frac) * path[lo] + frac * path[lo + 1], (path[lo + 1] - path[lo]) / dt

    def true_poi(tau: float) -> np.ndarray:
        return np.array([np.interp(tau, series.t_s, world[:, i]) for i in range(3)])

    def true_vel(tau: float) -> np.ndarray:
        k = min(max(int(math.floor((tau - t0) / dt)), 0), series.n - 2)
        return (world[k + 1] - world[k]) / dt

    delay_ticks = 0 if delay_free else int(round(actuation_s / tick))
    line = DelayLine(delay_ticks * tick)
    gains = track.gains
    for i in range(delay_ticks):  # what was commanded before the start
        line.push(start_s + (i - delay_ticks) * tick, command(start_s + (i - delay_ticks) * tick))
    errors, target_errors, arm_errors = [], [], []
    wall = time.perf_counter()
    for i in range(n_ticks):
        tau = start_s + i * tick
        line.push(tau, command(tau))
        target, velocity = line.pop(tau)  # issued actuation_s ago
        state = arm.observe()
        torque = cartesian_tracking_torque(state, target, velocity, rotation, np.zeros(3), q_start, gains)
        arm.step(state, torque)
        if tau >= test_start_s:
            truth = true_poi(tau)
            errors.append(np.linalg.norm(state.position - truth))
            target_errors.append(np.linalg.norm(target - truth))
            arm_errors.append(np.linalg.norm(state.position - target))
    e = np.array(errors) * 1e3
    return {"tracking_rmse_mm": float(np.sqrt(np.mean(e ** 2))), "tracking_max_mm": float(e.max()),
            "target_rmse_mm": float(np.sqrt(np.mean((np.array(target_errors) * 1e3) ** 2))),
            "arm_lag_rmse_mm": float(np.sqrt(np.mean((np.array(arm_errors) * 1e3) ** 2))),
            "ticks": n_ticks, "wall_s": time.perf_counter() - wall}


def compensate(series: HeartSeries, cfg: PredictorConfig, track: TrackConfig, models=("ar", "var", "lstm", "tcn"),
               sensing_s: float | None = None, actuation_s: float | None = None, seed: int = 0,
               progress: Callable[[str], None] | None = None) -> dict:
    from palpation_ros.config import config_dir, node_params, read_params_file
    from palpation_ros.robots.arm_sim import ArmSim
    from palpation_ros.robots.panda_model import PandaConfig, PandaModel

    sensing_s = cfg.sensing_delay_s if sensing_s is None else sensing_s
    actuation_s = track.track_actuation_delay_s if actuation_s is None else actuation_s
    require_length(series, cfg.train_samples + 10, "closed-loop compensation after training")
    dt = series.dt_s
    budget = LatencyBudget(sensing_s, cfg.inference_s, 0.0, actuation_s)  # IK: the law runs inside the 1 kHz tick
    max_horizon = int(math.ceil(budget.fractional_horizon(dt))) + 1
    robot = PandaConfig.from_params(node_params(read_params_file(config_dir() / "teleop.yaml"), "/**"))
    model = PandaModel(robot)
    arm = ArmSim(model)
    try:
        ready_pos, rotation = model.tool_pose(model.ready_q)
        to_world = PoiMapping(series.poi_mm[: cfg.train_samples].mean(axis=0),
                              ready_pos + np.array([0.0, 0.0, track.track_offset_above_ready_m])).to_world

        test_start = series.t_s[cfg.train_samples]
        start_s = test_start - SETTLE_S
        first = to_world(series.poi_mm[int(round((start_s - series.t_s[0]) / dt))])
        q_start = model.inverse_kinematics(first, rotation, model.ready_q)
        out: dict = {"budget_s": {"sensing": sensing_s, "inference": cfg.inference_s, "ik": 0.0,
                                  "actuation": actuation_s, "total": budget.total_s},
                     "horizon_steps": budget.horizon_steps(dt), "fractional_horizon_steps": budget.fractional_horizon(dt),
                     "max_horizon_steps": max_horizon, "dt_s": dt, "runs": {}}
        runs = out["runs"]
        runs["ideal"] = run_arm(series, None, 0.0, 0.0, 0.0, track, start_s, test_start, to_world, arm, q_start, rotation,
                                delay_free=True)
        runs["none"] = run_arm(series, None, sensing_s, 0.0, actuation_s, track, start_s, test_start, to_world, arm, q_start, rotation)
        if progress:
            progress("none")
        for kind in models:
            t = time.perf_counter()
            paths, stats = prediction_paths(series, kind, cfg, max_horizon, seed)
            train_s = time.perf_counter() - t
            inference = stats["inference_s_mean"]
            runs[kind] = run_arm(series, paths, sensing_s, inference, actuation_s, track, start_s, test_start, to_world, arm,
                                 q_start, rotation)
            runs[kind].update(train_and_stream_s=train_s, inference_s_mean=inference,
                              inference_s_max=stats["inference_s_max"])
            if progress:
                progress(kind)
    finally:
        arm.close()
    out["tracking_rmse_mm"] = {name: r["tracking_rmse_mm"] for name, r in runs.items() if name != "ideal"}
    predicted = {k: v for k, v in out["tracking_rmse_mm"].items() if k != "none"}
    if predicted:
        best = min(predicted, key=predicted.get)
        out["best"] = {"model": best, "tracking_rmse_mm": predicted[best],
                       "ratio_to_none": predicted[best] / out["tracking_rmse_mm"]["none"]}
    out["ideal_tracking_rmse_mm"] = runs["ideal"]["tracking_rmse_mm"]
    return out
