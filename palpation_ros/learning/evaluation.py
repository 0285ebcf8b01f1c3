"""Evaluating path models on held-out demonstrations, as seed 000 §3 does.

- Test phase (Fig. 4): every sample from the 51st on predicted from the true 50 before it.
- Rollout (Fig. 5): the whole path generated from the first 50 true samples only.

Both are compared with the demonstration per coordinate: mean absolute error (m) over the
predicted samples, and for the rollout the exact DTW distance (dtaidistance, no window, Euclidean
on one coordinate; m), averaged over the held-out demonstrations.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from palpation_ros.learning.dataset import Demonstration
from palpation_ros.learning.models import COORDINATES
from palpation_ros.learning.path import PathModel


def _per_coordinate(values: np.ndarray) -> dict[str, float]:
    return {c: float(v) for c, v in zip(COORDINATES, values)}


def _dtw_per_coordinate(path: np.ndarray, demo: np.ndarray) -> list[float]:
    """Exact DTW distance (dtaidistance, no window) between two (N, 3) paths, one per coordinate (m)."""
    from dtaidistance import dtw

    return [dtw.distance_fast(np.ascontiguousarray(path[:, k]), np.ascontiguousarray(demo[:, k])) for k in range(3)]


def rollouts(model: PathModel, demos: list[Demonstration]) -> list[np.ndarray]:
    """Each demonstration's path rolled out from its first window, as long as the demonstration."""
    w = model.window
    longest = max(len(d.xyz_m) for d in demos)
    paths = model.rollout(np.stack([d.xyz_m[:w] for d in demos]), longest)
    return [p[:len(d.xyz_m)] for p, d in zip(paths, demos)]


def evaluate_model(model: PathModel, demos: list[Demonstration]) -> dict:
    """``teacher_forced_mae_m``, ``rollout_mae_m`` and ``rollout_dtw`` ({x, y, z}) over ``demos``,
    plus the predictions (``_teacher_forced``, ``_rollouts``) for the plots."""
    if not demos:
        raise ValueError("no held-out demonstrations to evaluate on")
    w = model.window
    forced = [model.teacher_forced(d.xyz_m) for d in demos]
    rolled = rollouts(model, demos)
    truth = np.concatenate([d.xyz_m[w:] for d in demos])
    dtw_m = np.array([_dtw_per_coordinate(p, d.xyz_m) for p, d in zip(rolled, demos)])
    return {
        "teacher_forced_mae_m": _per_coordinate(np.abs(np.concatenate(forced) - truth).mean(axis=0)),
        "rollout_mae_m": _per_coordinate(np.abs(np.concatenate([p[w:] for p in rolled]) - truth).mean(axis=0)),
        "rollout_dtw": _per_coordinate(dtw_m.mean(axis=0)),
        "_teacher_forced": forced,
        "_rollouts": rolled,
    }


def _held(path: np.ndarray, n: int) -> np.ndarray:
    """``path`` sample by sample for ``n`` samples, holding its last one past its end."""
    return path[np.minimum(np.arange(n), len(path) - 1)]


def _running(demos: list[Demonstration], n: int) -> np.ndarray:
    """(demos, n, 3): each demonstration's first ``n`` samples, NaN once it has ended."""
    running = np.full((len(demos), n, 3), np.nan)
    for i, demo in enumerate(demos):
        running[i, : min(n, len(demo.xyz_m))] = demo.xyz_m[:n]
    return running


def demonstration_baseline(train: list[Demonstration], held_out: list[Demonstration], window: int) -> dict:
    """What a recorded demonstration scores as the path: every training demonstration, sample by
    sample from the first, against every held-out one, with the rollout's figures (``rollout_mae_m``
    from sample ``window`` on, ``rollout_dtw``; a shorter demonstration holds its last sample).

    The floor of the pointwise rollout MAE: a model that reproduced one demonstration exactly would
    score this, since the demonstrations differ in their timing (a stroke a little slower shifts every
    later sample). DTW, which aligns the timing, is the figure of the path's shape."""
    if not train or not held_out:
        raise ValueError("the demonstration baseline needs training and held-out demonstrations")
    errors, distances = [], []
    for demo in held_out:
        for other in train:
            errors.append(np.abs(_held(other.xyz_m, len(demo.xyz_m))[window:] - demo.xyz_m[window:]))
            distances.append(_dtw_per_coordinate(other.xyz_m, demo.xyz_m))
    return {"rollout_mae_m": _per_coordinate(np.concatenate(errors).mean(axis=0)),
            "rollout_dtw": _per_coordinate(np.mean(distances, axis=0)),
            "pairs": len(distances)}


def training_median_path(train: list[Demonstration], held_out: list[Demonstration], window: int) -> dict:
    """The best single path chosen without the held-out demonstrations: the training ones' pointwise
    median (each sample, each coordinate; held at its last sample past the longest), scored on the
    held-out ones as the rollout is (``rollout_mae_m``, ``rollout_dtw``).

    ``single_path_floor`` is the same median taken with hindsight, from the held-out ones, and it is
    optimistic: over n demonstrations that scatter alike (Gaussian), the true median path is expected
    1.20 times it for n = 4 and 1.08 times for n = 10, a further demonstration 1.70 and 1.53 times."""
    if not train or not held_out:
        raise ValueError("the training median path needs training and held-out demonstrations")
    n = max(len(d.xyz_m) for d in train)
    median = np.nanmedian(_running(train, n), axis=0)
    errors = [np.abs(_held(median, len(d.xyz_m))[window:] - d.xyz_m[window:]) for d in held_out]
    return {"rollout_mae_m": _per_coordinate(np.concatenate(errors).mean(axis=0)),
            "rollout_dtw": _per_coordinate(np.mean([_dtw_per_coordinate(median, d.xyz_m) for d in held_out], axis=0)),
            "demonstrations": len(train)}


def single_path_floor(held_out: list[Demonstration], window: int) -> dict:
    """The lowest rollout MAE that any one path scores on these held-out demonstrations (``rollout_mae_m``,
    pooled over every sample from ``window`` on, as the models are scored).

    At each sample t and per coordinate, the absolute errors are smallest around the median of the
    demonstrations still running at t, so that pointwise median is the best single path. It is taken
    from the held-out demonstrations themselves (in sample), so no path learnt from other
    demonstrations does better. A model can beat it only by what the first ``window`` samples of a
    demonstration tell it about the rest."""
    if not held_out:
        raise ValueError("the single-path floor needs held-out demonstrations")
    n = max(len(d.xyz_m) for d in held_out)
    if n <= window:
        raise ValueError(f"the single-path floor: every held-out demonstration is at most {window} samples long")
    running = _running(held_out, n)[:, window:]
    deviation = np.abs(running - np.nanmedian(running, axis=0))
    return {"rollout_mae_m": _per_coordinate(np.nanmean(deviation.reshape(-1, 3), axis=0)),
            "demonstrations": len(held_out)}


def public(result: dict) -> dict:
    """The result without the predictions (what ``--json`` prints)."""
    return {k: v for k, v in result.items() if not k.startswith("_")}


def table(results: dict[str, dict], baseline: dict | None = None, floor: dict | None = None,
          median: dict | None = None) -> str:
    """A table like seed 000's Table 1: per model, MAE (mm) of the test phase and of the rollout, and
    the rollout's DTW distance (m), per coordinate; then the ``demonstration_baseline``,
    ``training_median_path`` and ``single_path_floor`` rows if given."""
    header = (f"{'model':<8} {'test MAE x/y/z (mm)':>22} {'rollout MAE x/y/z (mm)':>24} "
              f"{'rollout DTW x/y/z (m)':>24}")
    lines = [header, "-" * len(header)]
    mm = lambda d: "/".join(f"{d[c] * 1e3:.2f}" for c in COORDINATES)  # noqa: E731
    m = lambda d: "/".join(f"{d[c]:.3f}" for c in COORDINATES)  # noqa: E731
    for name, r in results.items():
        lines.append(f"{name:<8} {mm(r['teacher_forced_mae_m']):>22} {mm(r['rollout_mae_m']):>24} "
                     f"{m(r['rollout_dtw']):>24}")
    notes = []
    if baseline is not None:
        lines.append(f"{'demo':<8} {'':>22} {mm(baseline['rollout_mae_m']):>24} {m(baseline['rollout_dtw']):>24}")
        notes.append(f"(demo: each training demonstration itself as the path, against each held-out one, "
                     f"{baseline['pairs']} pairs)")
    if median is not None:
        lines.append(f"{'median':<8} {'':>22} {mm(median['rollout_mae_m']):>24} {m(median['rollout_dtw']):>24}")
        notes.append(f"(median: the pointwise median of the {median['demonstrations']} training demonstrations "
                     "as the path, the best single path chosen without the held-out ones)")
    if floor is not None:
        lines.append(f"{'floor':<8} {'':>22} {mm(floor['rollout_mae_m']):>24}")
        notes.append(f"(floor: the best single path, the pointwise median of the {floor['demonstrations']} "
                     "held-out demonstrations themselves)")
    return "\n".join(lines + notes)


def plot(results: dict[str, dict], demos: list[Demonstration], out_dir: str | Path) -> list[str]:
    """PNGs of the first held-out demonstration: one per coordinate (truth, test phase and rollout
    of every model against time) and one of the 3D paths. Returns the files written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    demo = demos[0]
    w = len(demo.xyz_m) - len(next(iter(results.values()))["_teacher_forced"][0])  # the models' window
    t = np.arange(len(demo.xyz_m)) * demo.period_s
    files = []
    for k, c in enumerate(COORDINATES):
        fig, (forced_ax, rolled_ax) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
        for ax, key, title in ((forced_ax, "_teacher_forced", "test phase (inputs from the demonstration)"),
                               (rolled_ax, "_rollouts", f"rollout from the first {w} samples")):
            ax.plot(t, demo.xyz_m[:, k] * 1e3, "k-", lw=1.5, label="demonstration")
            for name, r in results.items():
                p = r[key][0]
                ax.plot(t[len(t) - len(p):], p[:, k] * 1e3, lw=1, label=name)
            ax.set_ylabel(f"{c} (mm, phantom frame)")
            ax.set_title(title, fontsize=10)
            ax.legend(loc="upper right", fontsize=8, ncol=5)
        rolled_ax.set_xlabel("t from the first contact (s)")
        fig.suptitle(f"{demo.name}: {c}")
        fig.tight_layout()
        files.append(str(out_dir / f"path_{c}.png"))
        fig.savefig(files[-1], dpi=100)
        plt.close(fig)
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*(demo.xyz_m.T * 1e3), "k-", lw=1.5, label="demonstration")
    for name, r in results.items():
        ax.plot(*(r["_rollouts"][0].T * 1e3), lw=1, label=f"{name} rollout")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.legend(fontsize=8)
    ax.set_title(f"{demo.name}: palpation path in the phantom frame")
    files.append(str(out_dir / "path_3d.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    return files
