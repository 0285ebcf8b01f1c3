"""A person at a terminal as the hand on the leader: keys nudge the hand target, space presses.

Keys (one press = one ``step_m``): w/s move the target along +x/−x, a/d along +y/−y, r/f up/down,
space toggles pressing with ``press_force_n`` (the pad then pushes down instead of holding its
height), h goes back to the start. The wrench is the scripted demonstrator's hand impedance.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.teleoperators.demonstrator import HandTarget

MOVES = {"w": (1, 0, 0), "s": (-1, 0, 0), "a": (0, 1, 0), "d": (0, -1, 0), "r": (0, 0, 1), "f": (0, 0, -1)}
HELP = "keys: w/s ±x, a/d ±y, r/f up/down, space press on/off, h home, q quit"


class KeyboardHand:
    def __init__(self, start_position: np.ndarray, rotation: np.ndarray, step_m: float = 0.005,
                 press_force_n: float = 3.0):
        self.start = np.array(start_position, dtype=float)
        self.position = self.start.copy()
        self.rotation = rotation
        self.step_m = step_m
        self.press_force_n = press_force_n
        self.pressing = False

    def handle(self, key: str) -> bool:
        """Apply one key; False for a key that means nothing here."""
        if key in MOVES:
            self.position += self.step_m * np.array(MOVES[key], dtype=float)
        elif key == " ":
            self.pressing = not self.pressing
        elif key == "h":
            self.position, self.pressing = self.start.copy(), False
        else:
            return False
        return True

    def target(self) -> HandTarget:
        return HandTarget(self.position.copy(), self.rotation, float(self.pressing), self.press_force_n,
                          "pressing" if self.pressing else "keyboard")
