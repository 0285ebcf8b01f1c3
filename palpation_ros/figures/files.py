"""The PNG files of one set of figures, the way every ``write_plots`` of the library writes them."""
from __future__ import annotations

from pathlib import Path


class FigureFiles:
    """Figures saved into the folder ``out`` (made if missing); ``paths`` lists what was written."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.paths: list[str] = []

    def save(self, fig, name: str, layout: bool = True) -> None:
        """Lay ``fig`` out (``layout``: False for a figure with a constrained layout), write it at
        100 dpi as ``out/name`` and close it."""
        import matplotlib.pyplot as plt

        if layout:
            fig.tight_layout()
        self.paths.append(str(self.out / name))
        fig.savefig(self.paths[-1], dpi=100)
        plt.close(fig)
