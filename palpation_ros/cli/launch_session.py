"""``palpation launch``'s session: start the graph's nodes in order, run it, stop it, summarise."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from palpation_ros.cli.launch_progress import Progress
from palpation_ros.cli.launch_summary import print_summary
from palpation_ros.cli.launch_terminal import TerminalHandover
from palpation_ros.graph import Launcher, NodeDied, StartTimeout
from palpation_ros.graph.running import StopSignals, run_until
from palpation_ros.graph.sites import PeerTopics


@dataclass
class LaunchedGraph:
    """What one ``palpation launch`` starts, checked before anything starts (``launch_run.py``)."""

    scenario: Any  # graph.scenarios.Scenario
    specs: list  # its processes (graph.scenarios.NodeSpec), in start order
    env: dict[str, str]  # every node's environment, and this process's while it runs
    params_file: Path
    topic_types: dict[str, tuple[str, str]]  # every topic that must have a publisher: (type, QoS kind)
    log_dir: Path
    plan: Any = None  # graph.sites' plan when this is one site of two
    bag: Path | None = None
    recorder: Any = None  # the recorder's NodeSpec when recording to ``bag``
    operators: list[str] = field(default_factory=list)  # the nodes that take this terminal
    operator_nice: int = 0  # their loop_nice, for the terminal's session while they run


def run_session(graph: LaunchedGraph, duration_s: float | None, start_timeout_s: float, stop_timeout_s: float) -> int:
    """Start ``graph`` (each node once the previous one's topics flow), run it for ``duration_s`` (None:
    until Ctrl-C) or until it ends, stop it in order, print the summary; the exit status."""
    # This process's participants join the graph's domain with its discovery and Fast DDS profile
    # (graph.env, exported by the caller) once these modules start rclpy: imported here, after that.
    from palpation_ros.ros.graph_probe import GraphMismatch, GraphProbe
    from palpation_ros.ros.run_watcher import RecordingStopped, RunWatcher, TriggerFailed

    scenario, specs, plan, bag, log_dir = graph.scenario, graph.specs, graph.plan, graph.bag, graph.log_dir
    params_file, env, recorder, topic_types = graph.params_file, graph.env, graph.recorder, graph.topic_types
    with StopSignals() as stop:
        launcher = Launcher(specs, log_dir, params_file=params_file, env=env, recorder=recorder,
                            stop_timeout_s=stop_timeout_s)
        handover = TerminalHandover(log_dir, graph.operators, graph.operator_nice) if graph.operators else None
        status, died = 0, False
        error = None  # said again once an operator's screen gives the terminal back: it draws over the first
        progress = Progress(duration_s)
        watcher = None
        try:
            launcher.prestart()  # the processes import their modules while this one starts rclpy and the probe
            if scenario.trigger or scenario.until or bag is not None:  # a recording is watched from its start
                watcher = RunWatcher(scenario, bag)
            probe = GraphProbe(topic_types, recording=bag is not None)
            try:
                started_at = time.monotonic()
                should_stop = lambda: stop.signal is not None or (  # noqa: E731
                    watcher is not None and watcher.stopped_recording())
                before = None if plan is None else (
                    lambda spec: probe.peer_missing(plan.before.get(spec.name, PeerTopics()), plan.other, plan.peer))
                complete = launcher.start(probe.missing, timeout_s=start_timeout_s, should_stop=should_stop,
                                          before=before)
                if complete and plan is not None:  # this site runs: now every topic of the other one
                    complete = launcher.wait(lambda: probe.peer_missing(plan.peer_topics, plan.other, plan.peer),
                                             started_at + start_timeout_s, start_timeout_s, should_stop,
                                             f"from the {plan.other} site at {plan.peer}")
            finally:
                probe.close()
            if watcher is not None and watcher.recording_stopped:
                raise RecordingStopped(f"{watcher.recording_stopped} (while the graph started); stopping: the bag "
                                       "keeps what was written before")
            if complete:
                print(f"all {len(scenario.expected_topics)} topics have a publisher "
                      f"({time.monotonic() - started_at:.1f} s to start); running", flush=True)
                begin = time.monotonic()
                if watcher is not None:
                    watcher.call_trigger(should_stop=lambda: stop.signal is not None or launcher.poll() is not None)

                def check(elapsed_s: float) -> str | None:
                    """Why the run ends now: a node died or the recording stopped (raised), the scenario finished."""
                    if (dead := launcher.poll()) is not None:
                        raise NodeDied(dead)
                    if watcher is not None and watcher.finished:
                        print(f"\n{watcher.finished}: stopping", flush=True)
                        return watcher.finished
                    if watcher is not None and watcher.stopped_recording():
                        progress.end()
                        raise RecordingStopped(f"{watcher.recording_stopped} ({elapsed_s:.1f} s into the run); "
                                               "stopping the run: the bag keeps what was written before")
                    progress.update(elapsed_s)
                    return None

                run_until(stop, duration_s, launcher.poll_s, check, began=lambda: begin,
                          wait=time.sleep if watcher is None else watcher.spin)
                progress.update(time.monotonic() - begin, force=True)
                progress.end()
            if stop.signal is not None:
                print(f"{stop.name}: stopping", flush=True)
        except NodeDied as err:
            progress.end()
            print(f"palpation launch: error: {err}", file=sys.stderr, flush=True)
            status, error = 1, str(err)
            died = True
        except (StartTimeout, GraphMismatch, TriggerFailed, RecordingStopped) as err:
            print(f"palpation launch: error: {err}", file=sys.stderr, flush=True)
            status, error = 1, str(err)
        finally:
            if watcher is not None:
                watcher.close()
            t0 = time.monotonic()
            launcher.stop(at_once=died)
            if handover is not None:
                handover.restore()
                if error is not None:
                    print(f"palpation launch: error: {error}", file=sys.stderr, flush=True)
            print(f"stopped every node in {time.monotonic() - t0:.1f} s", flush=True)
    unclean = launcher.unclean()
    if unclean and status == 0:
        print("palpation launch: error: not every node stopped cleanly: " + "; ".join(unclean),
              file=sys.stderr, flush=True)
        status = 1
    print_summary(launcher, bag, bag_table=not died)
    print(f"logs: {log_dir}", flush=True)
    return status
