"""The operator's terminal in key-at-a-time mode, restored on every way out.

``RawKeys`` puts standard input in cbreak mode (each key arrives at once, unechoed; Ctrl-C still
raises SIGINT) and restores the saved settings on ``close``: called from the node's ``finally``,
again at interpreter exit (``atexit``) and, if the process is stopped by SIGTERM or SIGHUP before
that, from the signal (chained to the handler that was there). The launcher also restores the
settings it saved once every node has stopped, which covers a node killed outright (SIGKILL).
"""
from __future__ import annotations

import atexit
import os
import select
import signal
import sys
import termios
import tty


class NotATerminal(ValueError):
    pass


def require_terminal(who: str) -> None:
    """NotATerminal unless standard input and output are both a TTY (a person can type and see)."""
    missing = [name for name, stream in (("input", sys.stdin), ("output", sys.stdout)) if not stream.isatty()]
    if missing:
        raise NotATerminal(f"{who} needs a terminal: standard {' and '.join(missing)} "
                           f"{'is' if len(missing) == 1 else 'are'} not a TTY (run it in a terminal, "
                           "not through a pipe or a redirect)")


class RawKeys:
    """Standard input one key at a time; ``read()`` returns the keys typed since the last call."""

    def __init__(self, who: str = "the keyboard operator"):
        require_terminal(who)
        self.fd = sys.stdin.fileno()
        self.saved = termios.tcgetattr(self.fd)
        self._previous = {}
        atexit.register(self.close)
        for signum in (signal.SIGTERM, signal.SIGHUP):
            self._previous[signum] = signal.signal(signum, self._on_signal)
        tty.setcbreak(self.fd)

    def _on_signal(self, signum, frame) -> None:
        self.close()
        previous = self._previous.get(signum)
        if callable(previous):
            previous(signum, frame)
        elif previous == signal.SIG_DFL:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)

    def read(self) -> str:
        keys = []
        while self.saved is not None and select.select([self.fd], [], [], 0.0)[0]:
            data = os.read(self.fd, 64)
            if not data:
                break
            keys.append(data.decode(errors="replace"))
        return "".join(keys)

    def close(self) -> None:
        """Restore the terminal as it was (idempotent)."""
        if self.saved is not None:
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
            except termios.error:
                pass
            self.saved = None


def save_terminal():
    """The terminal settings of standard input (None without a TTY), for ``restore_terminal``."""
    try:
        return termios.tcgetattr(sys.stdin.fileno()) if sys.stdin.isatty() else None
    except termios.error:
        return None


def restore_terminal(saved) -> None:
    if saved is not None:
        try:
            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, saved)
        except termios.error:
            pass
