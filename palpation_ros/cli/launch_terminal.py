"""The terminal handed over to an operator's node (``--operator keyboard``) while ``palpation launch`` runs."""
from __future__ import annotations

import sys
from pathlib import Path


class TerminalHandover:
    """While an operator's node has this terminal, the launcher's own messages go to
    ``<log_dir>/launch.log`` (its screen is not written over); ``restore`` gives the terminal back,
    with the settings it had (a node killed outright cannot restore them itself).

    The operator's node answers the leader's states (its hand closes the haptic loop) but must stay
    in the terminal's session for the keys, so that session gets the node's ``loop_nice`` while it
    runs (``set_autogroup_nice``), as every other node has its own; with the session at 0 the hand's
    wrenches came late under load and the leader flew off."""

    def __init__(self, log_dir: Path, operators: list[str], nice: int):
        from palpation_ros.autogroup import autogroup_nice, set_autogroup_nice
        from palpation_ros.teleoperators.terminal import save_terminal

        self.nice = autogroup_nice()
        if self.nice is not None and nice < self.nice:
            try:
                set_autogroup_nice(nice)
            except OSError as err:
                print(f"the operator's session keeps nice {self.nice} ({err}): its hand may lag on a busy machine")
        self.saved = save_terminal()
        self.log = open(log_dir / "launch.log", "a")
        print(f"{', '.join(operators)} has this terminal until the graph stops (q or Ctrl-C); the launcher's "
              f"messages: {self.log.name}", flush=True)
        self.stdout, sys.stdout = sys.stdout, self.log

    def restore(self) -> None:
        from palpation_ros.autogroup import set_autogroup_nice
        from palpation_ros.teleoperators.terminal import restore_terminal

        sys.stdout = self.stdout
        self.log.close()
        restore_terminal(self.saved)
        if self.nice is not None:
            try:
                set_autogroup_nice(self.nice)
            except OSError:
                pass  # the session keeps the operator's value; nothing the user can act on
