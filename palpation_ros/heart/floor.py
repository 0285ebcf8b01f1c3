"""How far below hold-last a forecast of this data can go: the beat's shape, and what remains after it.

A phantom heart driven by a motor repeats one beat. Fit that beat on the training samples, a Fourier
series of a fundamental f0 and K harmonics (f0 refined by least squares around the periodogram's peak,
K picked on the last tenth of the training samples),

    p̂(t) = c0 + c1 t + Σ_k a_k cos(2π k f0 t) + b_k sin(2π k f0 t),

and extend it over the test samples with no other input. Its test error (``periodic_rmse_mm``) is what
a model that knew the beat's exact shape and phase would leave. Whether anything beyond that is
predictable is asked directly: ridge regressions of the remaining error at t from the last L remaining
errors of every point (POI and APs) up to t − h, fitted on the training samples, scored on the test
samples, the best of several L and ridges *chosen on the test part* (``residual_forecast``). If even
that hindsight-tuned forecast does not beat the periodic fit, no linear forecast from the past does, and
the periodic error is the floor of the H-step RMSE on this data. Two more figures say what the
remaining error is: its own correlation over lags 1–10 (the share outside white noise's 95 % band) and
its correlation with the APs' at the same instant. Uncorrelated in time but shared by the points of one
frame looks like a per-frame measurement error of the tracker.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from palpation_ros.heart.data import HeartSeries
from palpation_ros.heart.metrics import per_axis_rmse, rmse

HEART_BAND_HZ = (0.5, 4.0)  # 30–240 beats per minute
HARMONIC_CHOICES = (4, 8, 12, 16, 20, 25, 30)
HISTORY_CHOICES = (5, 20, 35)
RIDGE_CHOICES = (1e-3, 1.0, 10.0, 100.0, 1000.0)
MAX_LAG = 10


def beat_design(t_s: np.ndarray, f0_hz: float, harmonics: int) -> np.ndarray:
    """Columns 1, t, then cos/sin of each harmonic k·f0 at the times ``t_s``."""
    cols = [np.ones_like(t_s), t_s - t_s[0]]
    for k in range(1, harmonics + 1):
        phase = 2 * np.pi * k * f0_hz * t_s
        cols += [np.cos(phase), np.sin(phase)]
    return np.stack(cols, axis=1)


def fit_beat(t_s: np.ndarray, y: np.ndarray, f0_hz: float, harmonics: int) -> np.ndarray:
    return np.linalg.lstsq(beat_design(t_s, f0_hz, harmonics), y, rcond=None)[0]


def fundamental_hz(t_s: np.ndarray, poi_mm: np.ndarray, harmonics: int = 8) -> float:
    """The beat's frequency: the summed periodogram's peak in HEART_BAND_HZ, refined within ± one
    frequency bin by least squares of the beat fit."""
    n, dt = len(t_s), float(np.median(np.diff(t_s)))
    trend = beat_design(t_s, 0.0, 0)  # offset and drift only
    detrended = poi_mm - trend @ np.linalg.lstsq(trend, poi_mm, rcond=None)[0]
    pad = 16 * n
    power = (np.abs(np.fft.rfft(detrended, pad, axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(pad, dt)
    band = (freqs >= HEART_BAND_HZ[0]) & (freqs <= HEART_BAND_HZ[1])
    if not band.any():
        raise ValueError(f"heart floor: a {dt * 1000:.0f} ms sampling cannot resolve {HEART_BAND_HZ} Hz")
    peak = float(freqs[band][np.argmax(power[band])])
    bin_hz = 1.0 / (n * dt)

    def residual(f):
        return float(np.sum((poi_mm - beat_design(t_s, f, harmonics) @ fit_beat(t_s, poi_mm, f, harmonics)) ** 2))

    return float(minimize_scalar(residual, bounds=(peak - bin_hz, peak + bin_hz), method="bounded",
                                 options={"xatol": 1e-6}).x)


def _lag_correlations_outside_band(error: np.ndarray) -> float:
    """Share of the per-axis correlations at lags 1 … MAX_LAG outside ±1.96/√n (0.05 for white noise)."""
    band = 1.96 / np.sqrt(len(error))
    outside = []
    for axis in error.T:
        a = axis - axis.mean()
        outside += [abs(np.corrcoef(a[:-lag], a[lag:])[0, 1]) > band for lag in range(1, MAX_LAG + 1)]
    return float(np.mean(outside))


def _residual_forecast(remaining: np.ndarray, n_train: int, test: np.ndarray, horizon: int) -> dict:
    """Best test RMSE (mm) of ridge regressions of the POI's remaining error at t on the last L remaining
    errors of every point up to t − horizon, fitted on rows whose target lies in the training part."""
    best = None
    for history in HISTORY_CHOICES:
        first = history + horizon - 1
        rows = np.arange(first, len(remaining))
        lags = np.stack([remaining[rows - horizon - i] for i in range(history)], axis=1).reshape(len(rows), -1)
        target = remaining[rows, :3]
        fit_rows = rows < n_train
        score_rows = np.isin(rows, test)
        mean, std = lags[fit_rows].mean(axis=0), lags[fit_rows].std(axis=0) + 1e-12
        z = (lags - mean) / std
        a, y = z[fit_rows], target[fit_rows]
        for ridge in RIDGE_CHOICES:
            weights = np.linalg.solve(a.T @ a + ridge * np.eye(a.shape[1]), a.T @ (y - y.mean(axis=0)))
            error = target[score_rows] - (z[score_rows] @ weights + y.mean(axis=0))
            score = rmse(error)[0]
            if best is None or score < best["rmse_mm"]:
                best = {"horizon": horizon, "rmse_mm": score, "history_steps": history, "ridge": ridge}
    return best


def predictability_floor(series: HeartSeries, n_train: int, test: np.ndarray, horizons: list[int]) -> dict:
    """The periodic fit's test error and whether the past predicts what it leaves (see the module)."""
    t = series.t_s
    points = np.hstack([series.poi_mm, series.aux_mm])
    train = slice(0, n_train)
    f0 = fundamental_hz(t[train], series.poi_mm[train])
    n_fit = int(round(0.9 * n_train))
    validation = np.arange(n_fit, n_train)
    scores = {}
    for k in HARMONIC_CHOICES:
        coef = fit_beat(t[:n_fit], series.poi_mm[:n_fit], f0, k)
        scores[k] = rmse(series.poi_mm[validation] - beat_design(t[validation], f0, k) @ coef)[0]
    harmonics = min(scores, key=scores.get)
    # One fit of every point's beat on the training part, extended over the whole series.
    remaining = points - beat_design(t, f0, harmonics) @ fit_beat(t[train], points[train], f0, harmonics)
    poi_test = remaining[test, :3]
    periodic, periodic_axis = rmse(poi_test)
    out = {"fundamental_hz": f0, "harmonics": harmonics,
           "periodic_rmse_mm": periodic, "periodic_rmse_per_axis_mm": per_axis_rmse(poi_test),
           "periodic_rmse_axis_mm": periodic_axis,
           "remaining_lag_correlations_outside_95_band": _lag_correlations_outside_band(poi_test),
           "residual_forecast": [_residual_forecast(remaining, n_train, test, h) for h in horizons]}
    if series.n_aux:
        aux_test = remaining[test, 3:]
        out["remaining_same_instant_aux_correlation_max"] = max(
            abs(float(np.corrcoef(poi_test[:, a], aux_test[:, j])[0, 1]))
            for a in range(3) for j in range(aux_test.shape[1]))
    return out
