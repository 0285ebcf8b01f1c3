"""PNG figures of an examination: the inclusion map (contrast to the surroundings) and the coverage."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from palpation_ros.examination.report import Examination
from palpation_ros.figures.files import FigureFiles

MM = 1000.0


def write_plots(examination: Examination, out: str | Path) -> list[str]:
    """Write ``inclusion_map.png`` and ``coverage.png`` into ``out``; returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    figures = FigureFiles(out)
    save = figures.save
    grid, phantom, found = examination.grid, examination.phantom, examination.map
    extent = [v * MM for v in grid.extent_m]
    def mark_inclusions(ax, colour):
        for inc in phantom.inclusions:
            ax.add_patch(Circle(inc.center_m[:2] * MM, inc.diameter_m / 2 * MM, fill=False, color=colour, lw=1.5,
                                ls="--", label="true inclusion" if inc is phantom.inclusions[0] else None))
        if found.inclusions:
            xy = np.array([inc.xy_m for inc in found.inclusions]) * MM
            ax.plot(xy[:, 0], xy[:, 1], "+", color=colour, ms=14, mew=2, label="estimated centre")
        ax.set_xlabel("x, repetition (mm)")
        ax.set_ylabel("y, stroke (mm)")
        ax.set_aspect("equal")

    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    image = ax.imshow(found.contrast.T, origin="lower", extent=extent, cmap="magma", vmin=0.8,
                      vmax=max(2.0, float(np.nanmax(found.contrast)) if np.isfinite(found.contrast).any() else 2.0))
    fig.colorbar(image, ax=ax, label="stiffness / surroundings")
    mark_inclusions(ax, "c")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.6)
    ax.set_title(f"{phantom.name}: inclusion map, {len(found.inclusions)} found\n"
                 f"(surroundings {found.background_pa_per_m / 1e6:.2f} MPa/m)")
    save(fig, "inclusion_map.png")

    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    ax.imshow(examination.covered.T, origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=1.3)
    path = examination.record.pad_in(phantom)[0] * MM
    ax.plot(path[:, 0], path[:, 1], color="0.4", lw=0.5, label="pad centre")
    mark_inclusions(ax, "r")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.6)
    ax.set_title(f"{phantom.name}: coverage {examination.coverage:.1%} of the top surface")
    save(fig, "coverage.png")
    return figures.paths
