"""An examination's report: the inclusions found and what finding them cost, as JSON and as text."""
from __future__ import annotations

import dataclasses

from palpation_ros.examiner.map import FoundInclusion


@dataclasses.dataclass(frozen=True)
class ExaminerReport:
    """One examination's result (``as_dict`` the JSON, ``text`` the same for people)."""

    phantom: str
    strategy: str
    state: str                 # done, or aborted (the replay's force limit)
    reason: str
    inclusions: list[FoundInclusion]
    coverage: float            # share of the surveyed top's area the pad touched
    time_s: float              # simulated palpation time, from leaving the ready pose to the last lift
    presses: int               # planned point presses
    slides: int                # planned slides
    contacts: int              # touch-downs the skin felt (presses, slides or a path's strokes)
    max_force_n: float         # the largest contact force of the examination
    readings: int              # skin readings that entered the map
    unresolved_share: float    # of the reachable top's cells, those the adaptive stopping rule counts open
    planning_s: float          # wall-clock seconds spent updating the map and choosing presses

    def as_dict(self) -> dict:
        return {"phantom": self.phantom, "strategy": self.strategy, "state": self.state, "reason": self.reason,
                "inclusions": [inc.as_dict() for inc in self.inclusions], "coverage": self.coverage,
                "time_s": self.time_s, "presses": self.presses, "slides": self.slides, "contacts": self.contacts,
                "max_force_n": self.max_force_n, "readings": self.readings,
                "unresolved_share": self.unresolved_share, "planning_s": self.planning_s}

    def text(self) -> str:
        lines = [f"{self.strategy} examination of {self.phantom}: {self.state}"
                 + (f" ({self.reason})" if self.reason else ""),
                 f"  time {self.time_s:.1f} s, {self.presses} presses, {self.slides} slides, {self.contacts} "
                 f"contacts, max force {self.max_force_n:.2f} N, coverage {self.coverage:.1%}, "
                 f"unresolved {self.unresolved_share:.1%}",
                 f"  {len(self.inclusions)} inclusion(s), phantom frame:"]
        for inc in self.inclusions:
            size = (f"diameter {1e3 * inc.diameter_m:.1f} mm, depth {1e3 * inc.depth_m:.1f} mm"
                    if inc.diameter_m is not None else "diameter and depth not constrained")
            lines.append(f"    ({1e3 * inc.centre_m[0]:.1f}, {1e3 * inc.centre_m[1]:.1f}, "
                         f"{1e3 * inc.centre_m[2]:.1f}) mm, {size}, confidence {inc.confidence:.2f}")
        return "\n".join(lines)

