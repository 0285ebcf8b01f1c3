"""How long ``palpation launch``'s graph has run, while it runs."""
from __future__ import annotations

import sys

PROGRESS_EVERY_S = 5.0  # when stdout is not a terminal: one progress line this often


class Progress:
    """The ``running: S s`` line: redrawn in place on a terminal, else one line every ``PROGRESS_EVERY_S``."""

    def __init__(self, duration: float | None):
        self.duration = duration
        self.tty = sys.stdout.isatty()
        self.last = -1e9

    def update(self, elapsed: float, force: bool = False) -> None:
        total = f" / {self.duration:.1f} s" if self.duration else " s (Ctrl-C to stop)"
        text = f"running: {elapsed:6.1f}{total}"
        if self.tty:
            if force or elapsed - self.last >= 0.1:
                print(f"\r{text}", end="", flush=True)
                self.last = elapsed
        elif force or elapsed - self.last >= PROGRESS_EVERY_S:
            print(text, flush=True)
            self.last = elapsed

    def end(self) -> None:
        if self.tty:
            print(flush=True)
