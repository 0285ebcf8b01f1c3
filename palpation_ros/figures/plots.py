"""A run's standard figures as PNG (``palpation plot``): forces, tracking, taxel maps, the pad's path.

- ``forces.png``: the contact force of the phantom on the pad, the wall's feedback force on the
  leader and the skin's summed normal force (N) over time;
- ``tracking.png``: the leader's and the follower's pad height, the tracking error (mm) and the
  follower's leader-state latency (p50 and p99 per second, ms);
- ``taxels.png``: the 4 × 6 normal-force map at (up to 12) evenly spaced moments of contact, on one
  colour scale;
- ``pad_path.png``: the pad's path over the phantom's top face (phantom frame, mm), coloured by the
  skin's normal force, with the phantom's footprint and inclusions.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from palpation_ros.figures.files import FigureFiles
from palpation_ros.figures.series import POSES, RunSeries
from palpation_ros.phantoms.phantom import Phantom

MM = 1000.0
TAXEL_FRAMES = 12
CONTACT_N = 0.1  # skin total above this: in contact (25× the noise of one taxel)
GAP_S = 0.1      # a stream silent this long (a stalled node, messages the bag lacks) is drawn broken


def _broken(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, values) with a NaN inserted in each gap over GAP_S, so a line is not drawn across it."""
    gaps = np.flatnonzero(np.diff(t) > GAP_S) + 1
    return np.insert(t.astype(float), gaps, np.nan), np.insert(values.astype(float), gaps, np.nan, axis=0)


def _normal_total(run: RunSeries) -> np.ndarray:
    return run.taxel_normal_n.reshape(len(run.taxel_normal_n), -1).sum(axis=1)


def write_figures(run: RunSeries, phantom: Phantom, out: str | Path) -> list[str]:
    """Write the module's four PNGs into ``out``; returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    figures = FigureFiles(out)
    save = figures.save

    # forces
    fig, ax = plt.subplots(figsize=(10, 4))
    for topic, label in (("/follower/contact_wrench", "contact (phantom on pad)"),
                         ("/leader/feedback_wrench", "feedback (wall on leader)")):
        if len(run.wrench_t[topic]):
            ax.plot(*_broken(run.wrench_t[topic], np.linalg.norm(run.force_n[topic], axis=1)), lw=0.8, label=label)
    if len(run.taxel_t):
        ax.plot(*_broken(run.taxel_t, _normal_total(run)), lw=0.8, label="skin, summed normal")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (N)")
    ax.set_title(f"{run.name}: forces")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "forces.png")

    # tracking
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for topic, label in zip(POSES, ("leader", "follower")):
        if len(run.pose_t[topic]):
            axes[0].plot(*_broken(run.pose_t[topic], run.pose_m[topic][:, 2] * MM), lw=0.8, label=label)
    axes[0].set_ylabel("pad height z (mm)")
    axes[0].legend(loc="upper right", fontsize=8)
    t, error = run.tracking_error_m()
    axes[1].plot(*_broken(t, error * MM), lw=0.6, color="C3")
    rms = f"RMS {np.sqrt(np.mean(error ** 2)) * MM:.2f} mm, max {error.max() * MM:.1f} mm" if len(error) else "no data"
    axes[1].set_ylabel("tracking error (mm)")
    axes[1].set_title(f"leader pad − follower pad: {rms}", fontsize=9)
    if len(run.latency_t):
        axes[2].plot(run.latency_t, run.latency_ms[:, 0], ".-", lw=0.8, label="p50")
        axes[2].plot(run.latency_t, run.latency_ms[:, 1], ".-", lw=0.8, label="p99")
        axes[2].legend(loc="upper right", fontsize=8)
    axes[2].set_ylabel("leader → follower\nlatency (ms)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{run.name}: tracking")
    save(fig, "tracking.png")

    # taxel maps over time
    touching = np.flatnonzero(_normal_total(run) > CONTACT_N) if len(run.taxel_t) else np.zeros(0, int)
    picks = np.zeros(0, int)
    if len(touching):  # the contact readings nearest to evenly spaced times over the contact
        times = np.linspace(run.taxel_t[touching[0]], run.taxel_t[touching[-1]], TAXEL_FRAMES)
        picks = np.unique(touching[np.abs(run.taxel_t[touching][None, :] - times[:, None]).argmin(axis=1)])
    fig, axes = plt.subplots(2, TAXEL_FRAMES // 2, figsize=(12, 4.2), squeeze=False, layout="constrained")
    vmax = max(float(run.taxel_normal_n[picks].max()), 1e-3) if len(picks) else 1.0
    image = None
    for ax, k in zip(axes.ravel(), [*picks, *[None] * TAXEL_FRAMES]):
        ax.set_xticks([])
        ax.set_yticks([])
        if k is None:
            ax.set_axis_off()
            continue
        image = ax.imshow(run.taxel_normal_n[k], cmap="viridis", vmin=0.0, vmax=vmax)
        ax.set_title(f"{run.taxel_t[k]:.1f} s", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label="taxel normal force (N)")
    fig.suptitle(f"{run.name}: taxel maps (rows × cols) during contact"
                 + ("" if len(picks) else ": the skin never touched"))
    save(fig, "taxels.png", layout=False)  # constrained layout already, for the shared colour bar

    # the pad's path on the phantom
    fig, ax = plt.subplots(figsize=(6.5, 6))
    half = phantom.size_m / 2 * MM
    ax.add_patch(Rectangle(-half, *(2 * half), fill=False, color="0.3", lw=1, label="top face"))
    for i, inc in enumerate(phantom.inclusions):
        ax.add_patch(Circle(inc.center_m[:2] * MM, inc.diameter_m / 2 * MM, fill=False, color="r", ls="--",
                            label="inclusion" if i == 0 else None))
    ft, fp = run.pose_t["/follower/ee_pose"], run.pose_m["/follower/ee_pose"]
    if len(ft):
        path = phantom.to_phantom(fp) * MM
        ax.plot(path[:, 0], path[:, 1], color="0.7", lw=0.5, label="pad centre")
        if len(run.taxel_t):
            at = np.clip(np.searchsorted(ft, run.taxel_t), 0, len(ft) - 1)
            force = _normal_total(run)
            pressed = force > CONTACT_N
            dots = ax.scatter(path[at[pressed], 0], path[at[pressed], 1], c=force[pressed], s=4, cmap="plasma")
            if pressed.any():
                fig.colorbar(dots, ax=ax, shrink=0.8, label="skin normal force (N)")
    ax.set_xlabel("x, repetition (mm)")
    ax.set_ylabel("y, stroke (mm)")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.6)
    ax.set_title(f"{run.name}: the pad's path on {phantom.name}")
    save(fig, "pad_path.png")
    return figures.paths
