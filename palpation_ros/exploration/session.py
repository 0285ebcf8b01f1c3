"""An exploration run as a list of palpations, without ROS: the ``explorer`` node's logic.

``palpation_tasks`` fixes the order and the site of every palpation (action by action, each class
``samples`` times, the class's sites in turn), the same for the in-process dataset generation and for
the node. ``ExplorationRun`` hands out each palpation's plan (``plan.py``, its placement jitter drawn
from (seed, action, class, sample) as in process), takes back the skin readings at the plan's sample
times, and turns them into the same ``PalpationDataset`` and analysis as ``palpation explore``.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from palpation_ros.exploration.actions import ExplorerConfig, on_off_actions
from palpation_ros.exploration.dataset import PalpationDataset
from palpation_ros.exploration.plan import PalpationPlan, palpation_rng, plan_palpation
from palpation_ros.phantoms.phantom import Phantom, Site


class Task(NamedTuple):
    action: int
    class_index: int
    label: str
    sample: int
    site: Site
    site_index: int


def palpation_tasks(phantom: Phantom, classes, action_ids, samples: int) -> list[Task]:
    """Every palpation of a run, in order; a class the phantom has no site of is a ValueError."""
    tasks = []
    for c in classes:
        if not any(s.label == c for s in phantom.sites):
            raise ValueError(f"phantom '{phantom.name}' has no site labelled '{c}'; it has "
                             f"{sorted({s.label for s in phantom.sites})}")
    for a in action_ids:
        for ci, c in enumerate(classes):
            sites = [s for s in phantom.sites if s.label == c]
            for j in range(samples):
                tasks.append(Task(int(a), ci, c, j, sites[j % len(sites)], j % len(sites)))
    return tasks


def readings_at(times_s: np.ndarray, readings: np.ndarray, sample_times_s: np.ndarray,
                max_gap_s: float) -> np.ndarray:
    """The reading nearest in time to each sample time: ``times_s`` (n,) increasing receive times,
    ``readings`` (n, ...). A sample time with no reading within ``max_gap_s`` is a ValueError (a stalled
    skin stream would otherwise pass a stale image off as the action's)."""
    times_s, readings = np.asarray(times_s, float), np.asarray(readings, float)
    if len(times_s) == 0:
        raise ValueError("no tactile reading was received during the palpation")
    right = np.clip(np.searchsorted(times_s, sample_times_s), 1, len(times_s) - 1) if len(times_s) > 1 else \
        np.zeros(len(sample_times_s), dtype=int)
    left = np.maximum(right - 1, 0)
    nearest = np.where(np.abs(times_s[left] - sample_times_s) <= np.abs(times_s[right] - sample_times_s), left, right)
    gaps = np.abs(times_s[nearest] - sample_times_s)
    if gaps.max() > max_gap_s:
        worst = int(np.argmax(gaps))
        raise ValueError(f"no tactile reading within {max_gap_s * 1e3:.0f} ms of sample {worst} "
                         f"(nearest {gaps[worst] * 1e3:.0f} ms away)")
    return readings[nearest]


class ExplorationRun:
    def __init__(self, phantom: Phantom, config: ExplorerConfig, classes, action_ids, down: np.ndarray):
        self.phantom, self.config, self.classes = phantom, config, list(classes)
        if len(self.classes) < 2:
            raise ValueError(f"an exploration needs at least two classes to discriminate; phantom "
                             f"'{phantom.name}' gives {self.classes or 'none'} (its sites' labels: choose a "
                             f"phantom with labelled sites, e.g. --phantom training_phantom_2)")
        if config.samples < 2:
            raise ValueError("an exploration needs at least 2 palpations per (class, action) to hold some out")
        self.actions = on_off_actions(config)
        self.tasks = palpation_tasks(phantom, self.classes, action_ids, config.samples)
        self.down = np.asarray(down, float)
        self.images: list[np.ndarray] = []   # (T, K) per finished palpation, in task order
        self.aborted: list[bool] = []

    @property
    def done(self) -> bool:
        return len(self.images) == len(self.tasks)

    @property
    def next_task(self) -> Task:
        return self.tasks[len(self.images)]

    def plan(self, task: Task) -> PalpationPlan:
        rng = palpation_rng(self.config.seed, task.action, task.class_index, task.sample)
        return plan_palpation(self.phantom, task.site, self.actions[task.action], self.config, self.down, rng)

    def record(self, image: np.ndarray, aborted: bool) -> None:
        """The next task's temporal tactile image (T, K), already reduced to the configured channel."""
        image = np.asarray(image, float)
        if image.shape[0] != self.config.time_samples:
            raise ValueError(f"a palpation needs {self.config.time_samples} time samples, got {image.shape[0]}")
        self.images.append(image)
        self.aborted.append(bool(aborted))

    def dataset(self) -> PalpationDataset:
        done = self.tasks[:len(self.images)]
        return PalpationDataset(np.array(self.images), np.array([t.action for t in done], dtype=np.int64),
                                np.array([t.label for t in done]), self.actions,
                                extras={"aborted": np.array(self.aborted), "site": np.array([t.site_index for t in done])})
