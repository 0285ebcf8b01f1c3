"""``palpation bench explore``: the seed-002 experiment in simulation, timed end to end.

The issue's target is the full experiment, 64 on/off actions × every class of the phantom × 20
palpations (3840 on Training Phantom 2), simulated and analysed in under 10 minutes on this machine,
on min(2, CPU count) worker processes unless told (``workers`` in config/exploration.yaml).
"""
from __future__ import annotations

import time

TARGET_S = 600.0


def bench_explore(phantom: str = "training_phantom_2", samples: int | None = None, workers: int | None = None,
                  seed: int | None = None, progress: bool = True) -> dict:
    from palpation_ros.exploration.actions import N_ACTIONS, ExplorerConfig, on_off_actions
    from palpation_ros.exploration.analysis import analyse
    from palpation_ros.exploration.rig import generate_dataset
    from palpation_ros.phantoms.phantom import Phantom

    cfg = ExplorerConfig.load(samples=samples, workers=workers, seed=seed)
    classes = sorted({s.label for s in Phantom.load(phantom).sites})
    start = time.perf_counter()
    ds, generation = generate_dataset(phantom, on_off_actions(cfg), classes, cfg.samples, cfg, workers=cfg.workers,
                                      seed=cfg.seed, progress=progress)
    generated = time.perf_counter()
    result = analyse(ds, cfg.train_fraction, cfg.seed, protocol=cfg.protocol, small=cfg.small_data)
    total = time.perf_counter() - start
    return {"phantom": phantom, "actions": N_ACTIONS, "classes": classes, "samples": cfg.samples,
            "palpations": generation["palpations"], "workers": cfg.workers,
            "generation_s": generated - start, "analysis_s": total - (generated - start), "total_s": total,
            "target_s": TARGET_S, "within_target": total < TARGET_S,
            "seconds_per_palpation": generation["seconds_per_palpation"],
            "realtime_factor_per_process": generation["realtime_factor_per_process"],
            "aborted": generation["aborted"], "max_force_n": generation["max_force_n"],
            "best_accuracy": result["best_accuracy"], "iterations_to_best": result["iterations_to_best"]}
