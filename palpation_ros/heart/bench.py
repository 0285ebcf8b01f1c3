"""``bench_heart()``: per-sample inference cost of the streaming predictors, against window recomputation.

All in one run, one thread, on a realistic generator recording (beat and breathing) with the settings
the chooser picks from its training part (``settings.choose``: the TCN's depth and window, the AR and
VAR orders): the TCN (POI + APs, one pass per sample: direct output) streaming with cached per-layer
state vs recomputing its window in torch (the model's ordinary forward, and the predict_window path);
the LSTM (2 × 600) with its carried state; AR, VAR and the dual Fourier series. Network weights are
trained briefly (timing does not depend on them). ``budget_inference_ms`` is the latency budget's
inference part (config ``inference_s``), what a step must stay within.
"""
from __future__ import annotations

import time

import numpy as np


def _time_per_call(fn, samples: np.ndarray, repeats: int = 3) -> float:
    """Best-of-``repeats`` mean time per call (s) over ``samples``."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for x in samples:
            fn(x)
        best = min(best, (time.perf_counter() - start) / len(samples))
    return best


def bench_heart(steps: int = 500, seed: int = 0) -> dict:
    import torch

    from palpation_ros.heart.config import load_configs
    from palpation_ros.heart.data import realistic
    from palpation_ros.heart.networks import NetForecaster
    from palpation_ros.heart.settings import choose
    from palpation_ros.heart.training import train

    torch.set_num_threads(1)
    series = realistic(duration_s=(600 + steps + 100) / 25.0, seed=seed)
    x = series.features(True)
    base = load_configs()[0].replace(tcn_multistep="direct", tcn_max_epochs=2, lstm_max_epochs=1)
    chosen = {kind: choose(kind, x[:600], series.dt_s, base).cfg for kind in ("tcn", "lstm", "ar", "var", "fourier")}
    cfg = chosen["tcn"]
    h = 5  # the compensation horizon (H = 4, and one more step to interpolate towards)
    tcn = train("tcn", x[:600], cfg, h, seed=seed)
    stream_samples = x[600:600 + steps]

    stream = tcn.stream()
    for row in x[:600]:
        stream.push(row)
    tcn_stream = _time_per_call(stream.push, stream_samples)

    w = tcn.window
    z = tcn.norm(x)
    windows = [torch.as_tensor(z[t - w + 1: t + 1][None], dtype=torch.float32) for t in range(600, 600 + steps)]
    with torch.no_grad():
        tcn_window = _time_per_call(tcn.net, windows)
    api_window = _time_per_call(lambda t: tcn.predict_series(x[t - w + 1: t + 1]), range(600, 600 + steps))

    rec = NetForecaster("tcn", x.shape[1], h, cfg.replace(tcn_multistep="recursive"))
    rec.norm = tcn.norm
    rec.out_scale, rec.out_mean = np.ones(x.shape[1]), np.zeros(x.shape[1])
    rec_stream = rec.stream()
    for row in x[:600]:
        rec_stream.push(row)
    tcn_recursive = _time_per_call(rec_stream.push, stream_samples[:200])

    lstm = train("lstm", x[:600], chosen["lstm"], h, seed=seed)
    lstm_stream = lstm.stream()
    for row in x[:100]:
        lstm_stream.push(row)
    lstm_step = _time_per_call(lstm_stream.push, stream_samples[:100], repeats=2)

    results = {}
    for kind in ("ar", "var", "fourier"):
        model = train(kind, x[:600], chosen[kind], h)  # as the node runs it (var: recursive)
        s = model.stream()
        for row in x[:600]:
            s.push(row)
        results[kind] = _time_per_call(s.push, stream_samples)

    return {
        "tcn_stream_step_ms": tcn_stream * 1e3,
        "tcn_window_step_ms": tcn_window * 1e3,
        "tcn_predict_window_step_ms": api_window * 1e3,  # predict_window path: normalise, forward, decode
        "tcn_speedup": tcn_window / tcn_stream,
        "tcn_recursive_h5_stream_step_ms": tcn_recursive * 1e3,
        "lstm_stream_step_ms": lstm_step * 1e3,
        "ar_stream_step_ms": results["ar"] * 1e3,
        "var_stream_step_ms": results["var"] * 1e3,
        "fourier_stream_step_ms": results["fourier"] * 1e3,
        "budget_inference_ms": base.inference_s * 1e3,
        "window_steps": w,
        "tcn_dilations": list(cfg.tcn_dilations),
        "tcn_receptive_field": cfg.tcn_receptive_field,
        "ar_order": chosen["ar"].ar_order,
        "var_order": chosen["var"].var_order,
        "inputs": int(x.shape[1]),
        "horizon_steps": h,
        "steps": steps,
        "threads": torch.get_num_threads(),
    }
