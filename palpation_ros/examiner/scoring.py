"""An examiner's report against the phantom's definition: what it found, what it missed, what it made up.

The definition is the ground truth and nothing else reads it (the examiner works from the camera's
cloud and the skin). Each true inclusion is matched to the nearest reported one within
``match_m`` (issue 25: 5 mm of its centre), nearest pairs first, one report to one inclusion; a
report matched to none is a false inclusion. The figures count the true inclusions the issue
targets (``eligible``: at least ``min_diameter_m`` across under at most ``max_cover_m`` of
silicone); a report within ``match_m`` of an ineligible one is neither found nor false.
Errors: the centre's in the top plane (phantom frame), estimate − truth for the diameter and the
depth (surface to centre, as ``depth_m`` in the definition).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.examiner.report import ExaminerReport
from palpation_ros.phantoms.phantom import Phantom

MATCH_M = 0.005
MIN_DIAMETER_M = 0.005
MAX_COVER_M = 0.010


@dataclasses.dataclass(frozen=True)
class TrueInclusion:
    label: str
    xy_m: np.ndarray
    diameter_m: float
    depth_m: float
    cover_m: float           # silicone over its top
    eligible: bool
    found: bool
    centre_error_m: float | None
    diameter_error_m: float | None
    depth_error_m: float | None

    def as_dict(self) -> dict:
        return {"label": self.label, "x_m": float(self.xy_m[0]), "y_m": float(self.xy_m[1]),
                "diameter_m": self.diameter_m, "depth_m": self.depth_m, "cover_m": self.cover_m,
                "eligible": self.eligible, "found": self.found, "centre_error_m": self.centre_error_m,
                "diameter_error_m": self.diameter_error_m, "depth_error_m": self.depth_error_m}


@dataclasses.dataclass(frozen=True)
class Score:
    phantom: str
    strategy: str
    inclusions: list[TrueInclusion]
    false_inclusions: int

    @property
    def eligible(self) -> list[TrueInclusion]:
        return [inc for inc in self.inclusions if inc.eligible]

    def as_dict(self) -> dict:
        eligible = self.eligible
        return {"phantom": self.phantom, "strategy": self.strategy,
                "true_inclusions": [inc.as_dict() for inc in self.inclusions],
                "eligible": len(eligible), "found": sum(inc.found for inc in eligible),
                "false_inclusions": self.false_inclusions}


def score_report(report: ExaminerReport, phantom: Phantom, match_m: float = MATCH_M,
                 min_diameter_m: float = MIN_DIAMETER_M, max_cover_m: float = MAX_COVER_M) -> Score:
    """Match ``report``'s inclusions to ``phantom``'s (module docstring)."""
    truths = phantom.inclusions
    found = report.inclusions
    distance = np.array([[float(np.linalg.norm(f.centre_m[:2] - t.center_m[:2])) for f in found] for t in truths]
                        ).reshape(len(truths), len(found))
    match: dict[int, int] = {}
    for flat in np.argsort(distance, axis=None):
        i, j = np.unravel_index(flat, distance.shape)
        if distance[i, j] > match_m:
            break
        if i not in match and j not in match.values():
            match[int(i)] = int(j)
    scored = []
    for i, truth in enumerate(truths):
        cover = truth.depth_m - truth.diameter_m / 2
        eligible = truth.diameter_m >= min_diameter_m - 1e-9 and cover <= max_cover_m + 1e-9
        j = match.get(i)
        estimate = found[j] if j is not None else None
        scored.append(TrueInclusion(
            truth.label, truth.center_m[:2].copy(), truth.diameter_m, truth.depth_m, cover, eligible,
            estimate is not None, float(distance[i, j]) if estimate is not None else None,
            estimate.diameter_m - truth.diameter_m if estimate is not None and estimate.diameter_m is not None else None,
            estimate.depth_m - truth.depth_m if estimate is not None and estimate.depth_m is not None else None))
    false = sum(1 for j in range(len(found)) if j not in match.values())
    return Score(phantom.name, report.strategy, scored, false)


# The detection-limit table's bins (mm): the generator draws 5-15 mm inclusions under 3-10 mm of silicone.
DIAMETER_BINS_MM = (5.0, 7.0, 10.0, 15.0)
COVER_BINS_MM = (3.0, 5.0, 7.5, 10.0)


def detection_limit(scores: list[Score]) -> dict:
    """Recall by diameter and by the silicone over the inclusion (rows: diameter bins, columns: cover
    bins, each [low, high) mm but the last, closed): how many true inclusions there and how many found."""
    count = np.zeros((len(DIAMETER_BINS_MM) - 1, len(COVER_BINS_MM) - 1), dtype=int)
    found = np.zeros_like(count)
    for inc in (inc for score in scores for inc in score.eligible):
        i = min(int(np.searchsorted(DIAMETER_BINS_MM, 1e3 * inc.diameter_m, side="right")) - 1, count.shape[0] - 1)
        j = min(int(np.searchsorted(COVER_BINS_MM, 1e3 * inc.cover_m, side="right")) - 1, count.shape[1] - 1)
        count[max(i, 0), max(j, 0)] += 1
        found[max(i, 0), max(j, 0)] += inc.found
    return {"diameter_bins_mm": list(DIAMETER_BINS_MM), "cover_bins_mm": list(COVER_BINS_MM),
            "inclusions": count.tolist(), "found": found.tolist()}


def summarise(scores: list[Score], reports: list[ExaminerReport]) -> dict:
    """One strategy's figures over its phantoms (the keys of ``palpation bench examine --json``)."""
    eligible = [inc for score in scores for inc in score.eligible]
    found = [inc for inc in eligible if inc.found]

    def stat(values, how):
        values = [v for v in values if v is not None]
        return float(how(values)) if values else None

    return {
        "phantoms": len(scores),
        "inclusions": len(eligible),
        "recall": len(found) / len(eligible) if eligible else None,
        "false_per_phantom": sum(s.false_inclusions for s in scores) / len(scores) if scores else None,
        "phantoms_without_false": (sum(s.false_inclusions == 0 for s in scores) / len(scores) if scores else None),
        "centre_error_mm_p90": stat([1e3 * inc.centre_error_m for inc in found], lambda v: np.percentile(v, 90)),
        "diameter_error_mm_median": stat([1e3 * abs(inc.diameter_error_m) if inc.diameter_error_m is not None
                                          else None for inc in found], np.median),
        "depth_error_mm_median": stat([1e3 * abs(inc.depth_error_m) if inc.depth_error_m is not None else None
                                       for inc in found], np.median),
        "time_s_median": stat([r.time_s for r in reports], np.median),
        "presses_median": stat([r.presses for r in reports], np.median),
        "contacts_median": stat([r.contacts for r in reports], np.median),
        "max_force_n": stat([r.max_force_n for r in reports], np.max),
        "aborted": sum(r.state != "done" for r in reports),
        "detection_limit": detection_limit(scores),
    }
