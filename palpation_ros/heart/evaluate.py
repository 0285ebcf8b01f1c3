"""The seed's offline protocol (§3.2–3.3): train on the first N samples, test on the rest, repeat.

For each model and repeat (seed = config seed + repeat), a model is trained on the first
``train_samples`` samples and predicts, from the true history up to t, the POI at t + h for every test
sample t + h (h-step prediction with ground-truth inputs). The settings (window, orders, TCN depth) are
chosen per model from the training part alone (``settings.choose``). Errors in mm over the test
samples, in both measures of ``metrics``: 3D Euclidean RMSE and per-axis RMSE (the seed's table); mean ± SD over the repeats; two-sided Welch t-tests between models per
horizon (the seed's Student t-test, without assuming equal variances: AR and VAR are deterministic, so
their SD is 0); hold-last (predict the newest sample) as the no-prediction baseline.
"""
from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Callable

import numpy as np

from palpation_ros.heart.config import MODELS, PredictorConfig
from palpation_ros.heart.data import HeartSeries, require_length
from palpation_ros.heart.floor import predictability_floor
from palpation_ros.heart.metrics import per_axis_rmse, rmse
from palpation_ros.heart.training import train
from palpation_ros.heart.settings import choose
from palpation_ros.heart.spatial import spatial_reference

DETERMINISTIC = ("ar", "var")


def parse_model_spec(spec: str, cfg: PredictorConfig) -> tuple[str, str, PredictorConfig]:
    """``kind[:direct|:recursive][:aux|:poi]`` → (label, kind, config for it)."""
    parts = [p.strip() for p in spec.split(":") if p.strip()]
    if not parts or parts[0] not in MODELS:
        raise ValueError(f"unknown model {spec!r}: expected one of {', '.join(MODELS)}, optionally with "
                         ":direct/:recursive and :aux/:poi (e.g. tcn:direct:poi)")
    kind, changes = parts[0], {}
    for option in parts[1:]:
        if option in ("direct", "recursive"):
            if kind == "ar":
                raise ValueError(f"{spec}: AR (seed Algorithm 1) is recursive only")
            changes[f"{kind}_multistep"] = option
        elif option in ("aux", "poi"):
            changes["use_aux"] = option == "aux"
        else:
            raise ValueError(f"{spec}: unknown option {option!r} (direct, recursive, aux, poi)")
    return spec, kind, cfg.replace(**changes)


def model_inputs(series: HeartSeries, kind: str, cfg: PredictorConfig) -> np.ndarray:
    return series.features(cfg.use_aux and kind != "ar")


def evaluate(series: HeartSeries, specs: list[str], horizons: list[int], repeats: int, cfg: PredictorConfig,
             progress: Callable[[str], None] | None = None, keep_predictions: bool = False) -> dict:
    n_train = cfg.train_samples
    h_max = max(horizons)
    if min(horizons) < 1:
        raise ValueError(f"horizons must be >= 1 step, got {horizons}")
    if repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {repeats}")
    require_length(series, n_train + h_max + 1, f"training on {n_train} samples and testing at horizon {h_max}")
    parsed = [parse_model_spec(s, cfg) for s in specs]
    chosen = {label: choose(kind, model_inputs(series, kind, c)[:n_train], series.dt_s, c) for label, kind, c in parsed}
    parsed = [(label, kind, chosen[label].cfg) for label, kind, _ in parsed]
    test = np.arange(n_train, series.n)
    window = max([c.cfg.window_steps for c in chosen.values()] + [1])
    test = test[test - h_max >= window]  # every horizon is scored on the same samples
    truth = series.poi_mm[test]
    rows, scores, kept, timing = [], {}, {}, {}
    for label, kind, model_cfg in parsed:
        x = model_inputs(series, kind, model_cfg)
        per_h = {h: [] for h in horizons}
        axes = {h: [] for h in horizons}
        axis_mean = {h: [] for h in horizons}
        train_s, model = [], None
        for r in range(repeats):
            start = time.perf_counter()
            if model is None or kind not in DETERMINISTIC:
                model = train(kind, x[:n_train], model_cfg, h_max, seed=model_cfg.seed + r)
                train_s.append(time.perf_counter() - start)
                predictions = model.predict_series(x)
            for h in horizons:
                # the test samples' predictions at horizon h, made h samples earlier
                error = predictions[test - h, h - 1] - truth
                total, per_axis = rmse(error)
                per_h[h].append(total)
                axes[h].append(per_axis)
                axis_mean[h].append(per_axis_rmse(error))
            if keep_predictions and r == 0:
                kept[label] = predictions
            if progress is not None:
                progress(label)
        timing[label] = {"train_s_mean": float(np.mean(train_s)), "trained_models": len(train_s),
                         **({"epochs_last": model.epochs_run, "best_epoch_last": model.best_epoch}
                            if hasattr(model, "epochs_run") else {}),
                         **({"ridge": model.ridge} if hasattr(model, "ridge") else {}),
                         **({"harmonics": list(model.harmonics), "q": model.q} if kind == "fourier" else {})}
        for h in horizons:
            values = np.array(per_h[h])
            scores[(label, h)] = values
            mean_axis = np.array(axis_mean[h])
            rows.append({"model": label, "horizon": h, "rmse_mm_mean": float(values.mean()),
                         "rmse_mm_sd": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                         "rmse_per_axis_mm_mean": float(mean_axis.mean()),
                         "rmse_per_axis_mm_sd": float(mean_axis.std(ddof=1)) if len(mean_axis) > 1 else 0.0,
                         "rmse_axis_mm_mean": np.mean(axes[h], axis=0).tolist(), "repeats": repeats})
    hold = []
    for h in horizons:
        error = series.poi_mm[test - h] - truth
        total, per_axis = rmse(error)
        hold.append({"horizon": h, "rmse_mm": total, "rmse_per_axis_mm": per_axis_rmse(error),
                     "rmse_axis_mm": per_axis})
    tests = []
    from scipy import stats

    for h in horizons:
        for (a, *_), (b, *_) in itertools.combinations(parsed, 2):
            va, vb = scores[(a, h)], scores[(b, h)]
            entry = {"horizon": h, "a": a, "b": b, "mean_diff_mm": float(va.mean() - vb.mean())}
            if len(va) < 2 or (np.ptp(va) == 0 and np.ptp(vb) == 0):
                entry.update(t=None, p=None, note="no spread to test (deterministic models or one repeat)")
            else:
                res = stats.ttest_ind(va, vb, equal_var=False)
                entry.update(t=float(res.statistic), p=float(res.pvalue))
            tests.append(entry)
    best = {}
    for h in horizons:
        cands = [r for r in rows if r["horizon"] == h]
        winner = min(cands, key=lambda r: r["rmse_mm_mean"])
        best[str(h)] = {"model": winner["model"], "rmse_mm_mean": winner["rmse_mm_mean"],
                        "rmse_per_axis_mm_mean": winner["rmse_per_axis_mm_mean"]}
    out = {"data": series.source, "samples": series.n, "train_samples": n_train, "test_samples": int(len(test)),
           "dt_s": series.dt_s, "horizons": horizons, "repeats": repeats, "results": rows, "hold_last": hold,
           "t_tests": tests, "best": best, "models": timing,
           "settings": {label: c.as_dict() for label, c in chosen.items()},
           # The ST-LSTM figure's protocol (zero horizon, the other points' true positions given): see spatial.py.
           "spatial_reference": spatial_reference(series, n_train, test),
           # The beat's periodic fit and whether the past predicts what it leaves: see floor.py.
           "predictability_floor": predictability_floor(series, n_train, test, horizons)}
    if keep_predictions:
        out["_predictions"] = kept
        out["_test"] = test
    return out


def plot(series: HeartSeries, result: dict, out_dir: str | Path, horizons: list[int]) -> list[str]:
    """PNG per horizon: prediction vs truth (3 axes) and 3D error over time, repeat 0 of each model."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    test = result["_test"]
    t = series.t_s[test]
    truth = series.poi_mm[test]
    files = []
    for h in horizons:
        fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
        for i, name in enumerate("xyz"):
            axes[i].plot(t, truth[:, i], "k-", lw=1.5, label="measured")
            axes[i].plot(t, series.poi_mm[test - h, i], color="0.6", lw=1, ls="--", label="hold last")
            axes[i].set_ylabel(f"{name} (mm)")
        axes[3].plot(t, np.linalg.norm(series.poi_mm[test - h] - truth, axis=1), color="0.6", ls="--", label="hold last")
        for label, pred in result["_predictions"].items():
            p = pred[test - h, h - 1]
            for i in range(3):
                axes[i].plot(t, p[:, i], lw=1, label=label)
            axes[3].plot(t, np.linalg.norm(p - truth, axis=1), lw=1, label=label)
        axes[3].set_ylabel("3D error (mm)")
        axes[3].set_xlabel("t (s)")
        axes[0].legend(loc="upper right", fontsize=8, ncol=3)
        axes[3].legend(loc="upper right", fontsize=8, ncol=3)
        fig.suptitle(f"{Path(series.source).name}: {h}-step prediction ({h * series.dt_s * 1e3:.0f} ms) on the test part")
        fig.tight_layout()
        path = out_dir / f"heart_prediction_h{h}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(str(path))
    return files
