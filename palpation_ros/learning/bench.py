"""``bench_paths()``: training time of the four path models and the time to roll out a whole path.

Trains RNN, LSTM, GRU and TCN (config/learning.yaml, one CPU thread) on the training part of a set
of demonstration bags, then times the free-running rollout of ``points`` samples from the first
window of a held-out demonstration for each (best of ``repeats``).
"""
from __future__ import annotations

import time

from palpation_ros.learning.dataset import DatasetConfig, load_demonstrations, split
from palpation_ros.learning.models import KINDS
from palpation_ros.learning.training import TrainingConfig, train


def bench_paths(bags: str, points: int = 3000, repeats: int = 2, progress: bool = False) -> dict:
    dataset, config = DatasetConfig.load(), TrainingConfig.load()
    start = time.perf_counter()
    demos = load_demonstrations(bags, dataset, progress=progress)
    read_s = time.perf_counter() - start
    train_demos, test_demos = split(demos, dataset)
    trained = train(list(KINDS), train_demos, test_demos, dataset, config, progress=progress)
    first = test_demos[0].xyz_m[:dataset.window_in]
    rollout_s = {}
    for name, model in trained.models.items():
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            model.rollout(first, points)
            best = min(best, time.perf_counter() - start)
        rollout_s[name] = best
    return {
        "demonstrations": len(demos),
        "train_demonstrations": len(train_demos),
        "train_samples": int(sum(len(d.xyz_m) for d in train_demos)),
        "read_bags_s": read_s,
        "layout": config.layout,
        "epochs": config.epochs,
        "threads": config.threads,
        "training_s": dict(trained.seconds),
        "training_total_s": sum(trained.seconds.values()),
        "rollout_points": points,
        "rollout_s": rollout_s,
    }
