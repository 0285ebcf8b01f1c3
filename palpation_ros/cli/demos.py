"""``palpation demos``: record scripted palpation demonstrations on the lockstep rig as MCAP bags."""
from __future__ import annotations

HELP = "record scripted demonstrations (lockstep rig, faster than real time) as rosbag2 MCAP bags"


def add_arguments(parser) -> None:
    parser.add_argument("--count", type=int, default=31, help="number of demonstrations (default 31, as the seed)")
    parser.add_argument("--phantom", default="silicone_block", help="phantom name in config/phantoms/")
    parser.add_argument("--out", required=True, help="output directory: one bag demo_<seed>/ per demonstration")
    parser.add_argument("--seed", type=int, default=0, help="demonstrator seed of the first demonstration; "
                                                           "the others take the next seeds")
    parser.add_argument("--duration", type=float, help="cut each demonstration to this many simulated seconds")
    parser.add_argument("--workers", type=int, default=1, choices=(1, 2), help="processes (the rig is one core)")
    parser.add_argument("--params-file", help="teleoperation params file (default: config/teleop.yaml)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the complete bags already in --out and record the others (an incomplete "
                             "bag, e.g. of a run killed or out of disk space, is recorded again)")


def _record(job) -> str:
    from palpation_ros.learning.demonstrations import record_demonstration

    out, phantom, seed, duration, params_file, queue = job
    record_demonstration(out, phantom, seed, duration, params_file=params_file, progress=queue.put)
    return str(out)


def run(args) -> int:
    import multiprocessing
    import queue as queue_module
    import shutil
    from concurrent.futures import ProcessPoolExecutor
    from pathlib import Path

    from tqdm import tqdm

    from palpation_ros.learning.demonstrations import demonstration_name, demonstration_seeds
    from palpation_ros.phantoms.phantom import Phantom

    Phantom.load(args.phantom)  # an unknown phantom fails here, before any worker starts
    if args.duration is not None and args.duration <= 0:
        raise ValueError(f"--duration must be > 0 s, got {args.duration}")
    out = Path(args.out)
    seeds = demonstration_seeds(args.count, args.seed)
    targets = [out / demonstration_name(s) for s in seeds]
    existing = [t for t in targets if t.exists()]
    if existing and not args.resume:
        raise ValueError(f"{len(existing)} demonstration bag(s) exist already, e.g. {existing[0]}; "
                         "choose another --out or --seed, or --resume")
    done = [t for t in existing if _complete(t)]
    for target in existing:
        if target not in done:
            print(f"recording {target} again: it is incomplete")
            shutil.rmtree(target)
    if done:
        print(f"keeping {len(done)} complete bag(s) already in {out}")
    seeds = [s for s, t in zip(seeds, targets) if t not in done]
    targets = [t for t in targets if t not in done]
    out.mkdir(parents=True, exist_ok=True)
    context = multiprocessing.get_context("spawn")
    with context.Manager() as manager, ProcessPoolExecutor(args.workers, mp_context=context) as pool:
        progress = manager.Queue()
        futures = [pool.submit(_record, (t, args.phantom, s, args.duration, args.params_file, progress))
                   for t, s in zip(targets, seeds)]
        total = len(targets) * args.duration if args.duration else None
        with tqdm(total=total, unit="sim s", desc=f"{len(targets)} demonstrations") as bar:
            while not all(f.done() for f in futures):
                try:
                    bar.update(progress.get(timeout=0.5))
                except queue_module.Empty:
                    pass
                bar.set_postfix(done=sum(f.done() for f in futures))
        for future in futures:
            future.result()  # re-raises a worker's error
    print(f"wrote {len(targets)} demonstration bags to {out}" + (f" (seeds {', '.join(map(str, seeds))})"
                                                                  if len(seeds) < 8 else
                                                                  f" (seeds {seeds[0]}..{seeds[-1]})"))
    return 0


def _complete(bag) -> bool:
    """Whether a bag was closed properly (every file has its summary) and reads."""
    from palpation_ros.bags.reader import BagReader

    try:
        reader = BagReader(bag)
        for _ in reader.messages():  # checks every chunk: opening a complete file reads only its summary
            pass
        return not reader.truncated_files
    except (ValueError, FileNotFoundError):
        return False
