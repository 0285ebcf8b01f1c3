"""``palpation bench examine``: each strategy on each phantom of a directory, in the lockstep rig, side by side.

Every (phantom, strategy) pair is one examination (``examiner.Examiner``: its own rig, camera
picture and map), run on ``workers`` processes; each report is scored against its phantom's
definition (``scoring.py``). The learned path is rolled out once, before the workers start, from a
fresh demonstration (``roll_out_learned_path``), and carried onto each phantom's surveyed surface
by its worker. The result: a ``summary`` per strategy (``scoring.summarise``) and a ``phantoms``
list with every examination's report and score.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from palpation_ros.examiner.config import ExaminerConfig
from palpation_ros.examiner.examiner import STRATEGIES

SUMMARY_COLUMNS = (("recall", "recall", "{:.2f}"), ("false/ph", "false_per_phantom", "{:.2f}"),
                   ("no false", "phantoms_without_false", "{:.0%}"), ("centre p90", "centre_error_mm_p90", "{:.1f} mm"),
                   ("diam med", "diameter_error_mm_median", "{:.1f} mm"), ("depth med", "depth_error_mm_median",
                                                                           "{:.1f} mm"),
                   ("time med", "time_s_median", "{:.0f} s"), ("presses", "presses_median", "{:.0f}"),
                   ("contacts", "contacts_median", "{:.0f}"), ("max F", "max_force_n", "{:.1f} N"))


def parse_strategies(text: str) -> list[str]:
    strategies = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [s for s in strategies if s not in STRATEGIES]
    if not strategies or unknown:
        raise ValueError(f"--strategies takes a comma-separated subset of {','.join(STRATEGIES)}, not '{text}'")
    return list(dict.fromkeys(strategies))


def phantom_files(directory: str | Path) -> list[Path]:
    files = sorted(Path(directory).glob("*.yaml"))
    if not Path(directory).is_dir() or not files:
        raise ValueError(f"--phantoms {directory}: no phantom files (*.yaml) there "
                         "(palpation phantoms generate --out DIR writes some)")
    return files


def _examine(task) -> dict:
    """One examination in a worker: (phantom file, strategy, config, learned path) → its entry."""
    from palpation_ros.examiner.examiner import Examiner
    from palpation_ros.examiner.scoring import score_report

    path, strategy, config, learned = task
    with Examiner(path, config) as examiner:
        report = examiner.run(strategy, learned)
        score = score_report(report, examiner.phantom)
    return {"report": report, "score": score}


def bench_examine(directory: str | Path, strategies: list[str], workers: int = 2,
                  config: ExaminerConfig | None = None, progress: bool = True) -> dict:
    """Examine every phantom of ``directory`` with every strategy (module docstring)."""
    import multiprocessing as mp

    from palpation_ros.examiner.examiner import roll_out_learned_path
    from palpation_ros.examiner.scoring import summarise
    from palpation_ros.phantoms.contact import Pad, PadConfig
    from palpation_ros.config import node_params, read_params_file

    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    config = config or ExaminerConfig.load()
    files = phantom_files(directory)
    learned = None
    if "learned" in strategies:
        pad = Pad(PadConfig.from_params(node_params(read_params_file(), "/**")))
        with tempfile.TemporaryDirectory(prefix="bench_examine_") as work:
            learned = roll_out_learned_path(config, work, pad.size_m)
    tasks = [(path, strategy, config, learned) for path in files for strategy in strategies]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), unit="examination", desc="bench examine")
    entries = []
    # Fork: the workers start with the modules imported and the learned path in memory.
    with mp.get_context("fork").Pool(min(workers, len(tasks))) as pool:
        for entry in pool.imap_unordered(_examine, tasks):
            entries.append(entry)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    entries.sort(key=lambda e: (e["report"].phantom, strategies.index(e["report"].strategy)))
    summary = {}
    for strategy in strategies:
        mine = [e for e in entries if e["report"].strategy == strategy]
        summary[strategy] = summarise([e["score"] for e in mine], [e["report"] for e in mine])
    return {"phantoms_dir": str(directory), "strategies": strategies, "workers": workers, "summary": summary,
            "phantoms": [{**e["report"].as_dict(), **e["score"].as_dict()} for e in entries]}


def format_table(result: dict) -> str:
    """The summary as one table, a row per strategy, then a row per examination."""
    width = max(len(s) for s in result["strategies"]) + 2
    lines = [f"{len(result['phantoms']) // max(1, len(result['strategies']))} phantoms from "
             f"{result['phantoms_dir']}, lockstep rig",
             f"  {'strategy':<{width}}" + "".join(f"{name:>12}" for name, _, _ in SUMMARY_COLUMNS)]
    for strategy in result["strategies"]:
        row = result["summary"][strategy]
        cells = [fmt.format(row[key]) if row[key] is not None else "-" for _, key, fmt in SUMMARY_COLUMNS]
        lines.append(f"  {strategy:<{width}}" + "".join(f"{cell:>12}" for cell in cells))
    for strategy in result["strategies"]:
        lines += ["", f"  {strategy}: found / inclusions, by diameter (rows) and silicone over it (columns)",
                  *detection_table(result["summary"][strategy]["detection_limit"])]
    lines.append("")
    lines.append(f"  {'phantom':<12} {'strategy':<{width}} {'found':>7} {'false':>6} {'time':>7} {'presses':>8} "
                 f"{'contacts':>9} {'max F':>7} {'state':>8}")
    for entry in result["phantoms"]:
        lines.append(f"  {entry['phantom']:<12} {entry['strategy']:<{width}} {entry['found']:>3}/{entry['eligible']:<3} "
                     f"{entry['false_inclusions']:>6} {entry['time_s']:>6.0f}s {entry['presses']:>8} "
                     f"{entry['contacts']:>9} {entry['max_force_n']:>6.1f}N {entry['state']:>8}")
    return "\n".join(lines)


def detection_table(table: dict) -> list[str]:
    """``scoring.detection_limit`` as text rows."""
    d, c = table["diameter_bins_mm"], table["cover_bins_mm"]
    header = f"    {'diameter':<12}" + "".join(f"{f'{c[j]:g}-{c[j + 1]:g} mm':>13}" for j in range(len(c) - 1))
    rows = [header]
    for i in range(len(d) - 1):
        cells = [f"{table['found'][i][j]}/{table['inclusions'][i][j]}" if table["inclusions"][i][j] else "-"
                 for j in range(len(c) - 1)]
        rows.append(f"    {f'{d[i]:g}-{d[i + 1]:g} mm':<12}" + "".join(f"{cell:>13}" for cell in cells))
    return rows
