"""A launched run until it ends: its duration, a stop signal (Ctrl-C, SIGTERM, a closed terminal), or
what its caller sees end it (a node that died, a site that stopped, a scenario that finished).

The one loop of ``palpation launch`` and of its two emulated sites (``cli/launch_sites.py``).
"""
from __future__ import annotations

import signal
import time
from typing import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopSignals:
    """While in this context the stop signals only note that a stop was asked (``signal``): the run's
    loop sees it at its next poll and the caller then stops what it started, in order (a
    KeyboardInterrupt could land in the middle of that)."""

    def __init__(self):
        self.signal: int | None = None
        self._previous: dict = {}

    def __enter__(self) -> "StopSignals":
        self._previous = {s: signal.signal(s, self._request) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def _request(self, signum, frame) -> None:
        self.signal = signum

    @property
    def name(self) -> str | None:
        """The signal's name (``SIGINT``...), None while none came."""
        return None if self.signal is None else signal.Signals(self.signal).name


def run_until(stop: StopSignals, duration_s: float | None, poll_s: float,
              check: Callable[[float | None], str | None] = lambda elapsed_s: None,
              began: Callable[[], float | None] | None = None,
              wait: Callable[[float], None] = time.sleep) -> str | None:
    """Poll every ``poll_s`` until a stop signal (returns its name), ``check(elapsed_s)`` returns why
    the run ended (returns that), or ``duration_s`` seconds (None: no limit) have passed since the run
    began (returns None). ``began()`` is the ``time.monotonic()`` the run began at, None while it has
    not (default: this call's); ``elapsed_s`` is None until then. ``check`` may raise to end the run
    with an error; ``wait(poll_s)`` waits (serving a node meanwhile, say)."""
    begin = time.monotonic() if began is None else None
    while stop.signal is None:
        if begin is None:
            begin = began()
        elapsed_s = None if begin is None else time.monotonic() - begin
        if (reason := check(elapsed_s)) is not None:
            return reason
        if elapsed_s is not None and duration_s is not None and elapsed_s >= duration_s:
            return None
        wait(poll_s)
    return stop.name
