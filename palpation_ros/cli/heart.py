"""``palpation heart eval|compensate``: heart-motion prediction offline, and the closed loop on the follower."""
from __future__ import annotations

import json
import sys
import time

HELP = "heart-motion prediction (seed 001): 'eval' = the offline protocol, 'compensate' = closed-loop tracking"


def _ints(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"expected comma-separated integers, got {text!r}") from None
    if not values:
        raise ValueError("expected at least one value")
    return values


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    common = []
    for name, text in (("eval", "train on the first N samples, test on the rest, mean ± SD over repeats"),
                       ("compensate", "the follower's pad tracks the POI with a real arm's delay, per model")):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("--data",
                       help="a CSV (t,x,y,z[,aux1_x,...]), an MCAP bag, 'synthetic' or 'realistic[:SEED]' "
                            "(default: the shipped phantom-heart data, data/heart/phantom_heart.csv)")
        p.add_argument("--topic", default="/heart/poi", help="PointStamped POI topic of a bag")
        p.add_argument("--aux-topics", default="", help="comma-separated PointStamped AP topics of a bag")
        p.add_argument("--params-file", help="heart params file (default config/heart.yaml)")
        p.add_argument("--json", action="store_true", help="print one JSON object")
        p.add_argument("--threads", type=int, default=1,
                       help="torch threads (default 1: these machines are shared)")
        common.append(p)
    ev, comp = common
    ev.add_argument("--models", default="ar,var,lstm,tcn",
                    help="comma-separated ar,var,fourier,lstm,tcn, each optionally :direct/:recursive and :aux/:poi")
    ev.add_argument("--horizons", default="1,4,5,10,20", help="steps ahead, comma-separated")
    ev.add_argument("--repeats", type=int, default=20, help="trainings per model (seeds seed … seed+repeats-1)")
    ev.add_argument("--plots", metavar="DIR", help="write PNG plots of prediction vs truth and error over time")
    comp.add_argument("--models", default="ar,var,lstm,tcn", help="comma-separated ar,var,lstm,tcn")
    comp.add_argument("--actuation-delay", type=float, help="s (default: track_actuation_delay_s, 0.136)")
    comp.add_argument("--sensing-delay", type=float, help="s (default: sensing_delay_s, 0.019)")
    comp.add_argument("--seed", type=int, default=0)


def _print_eval(result: dict) -> None:
    hold = {h["horizon"]: h for h in result["hold_last"]}
    print(f"{result['data']}: {result['samples']} samples, train {result['train_samples']}, "
          f"test {result['test_samples']}, {result['repeats']} repeats; RMSE in mm, each cell "
          "3D (mean ± SD) | per-axis (the mean of the x, y, z RMSEs: seed 001's table)")
    print("  settings from the training part:")
    for label, chosen in result["settings"].items():
        print(f"    {label}: " + "; ".join(chosen["reasons"]))
    models = list(dict.fromkeys(r["model"] for r in result["results"]))
    print(f"  {'horizon':>7}  {'hold last':>15}  " + "  ".join(f"{m:>23}" for m in models))
    for h in result["horizons"]:
        cells = []
        for m in models:
            r = next(r for r in result["results"] if r["model"] == m and r["horizon"] == h)
            cells.append(f"{r['rmse_mm_mean']:.3f} ± {r['rmse_mm_sd']:.3f} | {r['rmse_per_axis_mm_mean']:.3f}".rjust(23))
        print(f"  {h:>7}  {hold[h]['rmse_mm']:>7.3f} | {hold[h]['rmse_per_axis_mm']:.3f}  " + "  ".join(cells))
    print("  best: " + ", ".join(f"H={h}: {b['model']} {b['rmse_mm_mean']:.3f} | {b['rmse_per_axis_mm_mean']:.3f} "
                                 f"({100 * b['rmse_mm_mean'] / hold[int(h)]['rmse_mm']:.0f} % of hold last)"
                                 for h, b in result["best"].items()))
    for t in result["t_tests"]:
        p = "n/a" if t["p"] is None else f"{t['p']:.2g}"
        print(f"  t-test H={t['horizon']}: {t['a']} vs {t['b']}: Δ = {t['mean_diff_mm']:+.3f} mm, p = {p}")
    if result["spatial_reference"]:
        print("  reference, no horizon: each point from the others at the same instant (the ST-LSTM figure's "
              "protocol): " + ", ".join(f"{r['point']} {r['rmse_mm']:.3f}" for r in result["spatial_reference"]))
    floor = result["predictability_floor"]
    print(f"  floor: the beat ({floor['fundamental_hz']:.4f} Hz, {floor['harmonics']} harmonics) fitted on the "
          f"training part and extended leaves {floor['periodic_rmse_mm']:.3f} | {floor['periodic_rmse_per_axis_mm']:.3f} mm; "
          "forecasting what it leaves "
          "from the past (best with hindsight): "
          + ", ".join(f"H={r['horizon']}: {r['rmse_mm']:.3f}" for r in floor["residual_forecast"]))
    print(f"  wall time {result['wall_s']:.1f} s")


def run(args) -> int:
    import torch
    from tqdm import tqdm

    from palpation_ros.heart.config import load_configs
    from palpation_ros.heart.data import load

    torch.set_num_threads(max(1, args.threads))
    cfg, track, _ = load_configs(args.params_file)
    aux_topics = tuple(t for t in args.aux_topics.split(",") if t)
    if args.data is None:
        from palpation_ros.config import PHANTOM_HEART_CSV, data_dir
        args.data = str(data_dir() / PHANTOM_HEART_CSV)
    series = load(args.data, args.topic, aux_topics)
    specs = [m.strip() for m in args.models.split(",") if m.strip()]
    start = time.perf_counter()
    if args.action == "eval":
        from palpation_ros.heart.evaluate import evaluate, parse_model_spec, plot

        horizons = _ints(args.horizons)
        for spec in specs:
            parse_model_spec(spec, cfg)  # fail before any training
        with tqdm(total=len(specs) * args.repeats, desc="heart eval", file=sys.stderr, unit="model",
                  disable=None) as bar:
            result = evaluate(series, specs, horizons, args.repeats, cfg,
                              progress=lambda label: (bar.set_postfix_str(label), bar.update(1)),
                              keep_predictions=bool(args.plots))
        if args.plots:
            result["plots"] = plot(series, result, args.plots, horizons)
        result.pop("_predictions", None)
        result.pop("_test", None)
        result["wall_s"] = time.perf_counter() - start
        if args.json:
            print(json.dumps(result))
        else:
            _print_eval(result)
        return 0
    from palpation_ros.heart.compensate import compensate
    from palpation_ros.heart.config import MODELS

    bad = [m for m in specs if m not in MODELS]
    if bad:
        raise ValueError(f"unknown model(s) {', '.join(bad)} (ar, var, lstm, tcn)")
    with tqdm(total=len(specs) + 1, desc="heart compensate", file=sys.stderr, unit="run", disable=None) as bar:
        result = compensate(series, cfg, track, tuple(specs), args.sensing_delay, args.actuation_delay, args.seed,
                            progress=lambda label: (bar.set_postfix_str(label), bar.update(1)))
    result["wall_s"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(result, default=float))
    else:
        _print_compensate(series.source, result)
    return 0


def _print_compensate(source: str, result: dict) -> None:
    b = result["budget_s"]
    print(f"{source}: latency {b['total'] * 1e3:.1f} ms (sensing {b['sensing'] * 1e3:.1f}, actuation "
          f"{b['actuation'] * 1e3:.1f}) = {result['fractional_horizon_steps']:.2f} steps (H = {result['horizon_steps']})")
    print(f"  tracking RMSE of the pad against the POI (mm); the arm alone, with no delay: "
          f"{result['ideal_tracking_rmse_mm']:.3f}")
    for name, value in result["tracking_rmse_mm"].items():
        r = result["runs"][name]
        print(f"  {name:<6} {value:7.3f}   (target {r['target_rmse_mm']:.3f}, arm lag {r['arm_lag_rmse_mm']:.3f})")
    if "best" in result:
        print(f"  best: {result['best']['model']}, {100 * result['best']['ratio_to_none']:.0f} % of no prediction")
    print(f"  wall time {result['wall_s']:.1f} s")
