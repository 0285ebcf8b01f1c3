"""A node process's start, spin and stop.

``main_for(NodeClass)`` is the few lines of every node's ``main()``. SIGINT and SIGTERM only set
``SHUTDOWN`` (rclpy's own handler is off), which is checked between callbacks: the node finishes its
tick, logs its totals and closes its resources (a bag, a simulator) while the ROS context is still
alive. (Raising KeyboardInterrupt from the handler instead can land inside rclpy's C++ calls and
crash the node on its way out.)

What the process reads of a node is the node contract (``ros/node.py``). A node with a fixed-rate
loop (``ros/loop.py``) runs it; the loop takes its own messages and lets a
SingleThreadedExecutor serve the rest every 50 ms. Several nodes may share a process
(``python -m palpation_ros.nodes``): their loops run together, and serve the nodes without one. A node alone that
only answers messages is served by rclpy's EventsExecutor (``rclpy.experimental``, public since
rclpy 7.1.4), which runs each callback as its message arrives, in C++: a node that answers a 500 Hz
stream then wakes 500 times a second instead of polling at 1 kHz (the wall model went from 0.31 to
0.27-0.29 of a core, docs/history.md, 2026-12-16). A node with a task of its own (the bag player's
playback) runs it alone in the process.
"""
from __future__ import annotations

import inspect
import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from palpation_ros.autogroup import set_autogroup_nice
from palpation_ros.process_exit import exit_without_teardown
from palpation_ros.ros.node import PalpationNode, composition_refusals, contract_violations, node_name
from palpation_ros.ros.params import declare
from palpation_ros.start_gate import wait_for_turn

SHUTDOWN = threading.Event()  # set by SIGINT / SIGTERM (see main_for)
SPIN_TIMEOUT_S = 0.1  # how soon a stop request is seen when nothing else happens


def request_shutdown(signum=None, frame=None) -> None:
    SHUTDOWN.set()


def spin_until_shutdown(executor: EventsExecutor) -> None:
    """Serve the executor's nodes until SIGINT / SIGTERM or the context's shutdown.

    Each call runs every event for ``SPIN_TIMEOUT_S`` (a future that never completes) without coming
    back to Python per message, as ``spin_once`` does (about 50 µs a call here)."""
    never = Future()
    while rclpy.ok() and not SHUTDOWN.is_set():
        executor.spin_until_future_complete(never, timeout_sec=SPIN_TIMEOUT_S)


def set_priority(nodes: list[Node]) -> None:
    """Apply the nodes' ``loop_nice`` and ``loop_realtime_priority`` to every thread of the process
    (the DDS threads that carry its messages too: Linux schedules each thread on its own); with
    several nodes in the process, the most urgent of their values.

    The haptic loop's nodes run at nice −10 (config/teleop.yaml), the wall and the demonstrator among
    them: left at 0 beside the arms at −10 on a saturated 2-core machine, the wall answered the
    leader's poses 49 ms late (p50). A real-time loop that cannot keep up would hold its core; the
    loops' catch-up limit bounds a burst, and the kernel's real-time throttling (sched_rt_runtime_us,
    95 % by default) keeps a share for everything else."""
    nice = min(declare(node, "loop_nice", 0, "scheduling nice value of this process's threads, -20..19 (below 0 "
                       "needs root or CAP_SYS_NICE): a busy machine then serves this node first", -20, 19)
               for node in nodes)
    realtime_priority = max(declare(node, "loop_realtime_priority", 0, "SCHED_FIFO priority of this process's "
                                    "threads, 1..98, 0 = the normal scheduler (needs root or CAP_SYS_NICE): the "
                                    "node then preempts every normal process at once", 0, 98) for node in nodes)
    logger = nodes[0].get_logger()
    threads = [int(t) for t in os.listdir("/proc/self/task")]
    if nice != 0:
        try:
            for thread in threads:
                os.setpriority(os.PRIO_PROCESS, thread, nice)
            if os.getsid(0) == os.getpid():
                set_autogroup_nice(nice)
        except (OSError, AttributeError) as err:
            logger.warn(f"loop_nice {nice} not applied ({err}): running at the default priority")
    if realtime_priority > 0:
        try:
            for thread in threads:
                os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(realtime_priority))
        except (OSError, AttributeError) as err:
            logger.warn(f"loop_realtime_priority {realtime_priority} not applied ({err}): "
                        "running under the normal scheduler")


def spin(nodes: list[PalpationNode]) -> None:
    """Run the process's nodes until SIGINT / SIGTERM or shutdown, then shut down, close and destroy each cleanly.

    A node's ``task`` (it runs alone) is called in this thread. Otherwise the nodes' loops
    (``FixedRateLoop``) run together in this thread, and the fastest loop also takes the messages of the
    nodes without one (they answer within one tick); without any loop, the EventsExecutor serves the
    nodes. A stop request is seen between ticks or callbacks, never inside one."""
    from palpation_ros.ros.loop import run_together  # loop.py reads SHUTDOWN from here

    problems = [problem for node in nodes for problem in contract_violations(node)]
    if problems:
        raise TypeError("; ".join(problems))
    tasks = [node.task for node in nodes if node.task is not None]
    loops = sorted((node.loop for node in nodes if node.loop is not None), key=lambda loop: -loop.rate_hz)
    executor = SingleThreadedExecutor() if loops else EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    if loops:
        loops[0].serves = [node for node in nodes if node.loop is None]
    set_priority(nodes)
    try:
        if tasks:
            tasks[0]()
        elif loops:
            run_together(loops, executor)
        else:
            spin_until_shutdown(executor)
        if rclpy.ok():
            for node in nodes:
                node.on_shutdown()
    except ExternalShutdownException:
        pass
    finally:
        for node in reversed(nodes):
            if node.diagnostics is not None:
                node.get_logger().info(node.diagnostics.summary())
            node.close()
            executor.remove_node(node)
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()


def catch_stop_signals() -> None:
    """From now on SIGINT and SIGTERM set ``SHUTDOWN`` (also when started with SIGINT ignored, `cmd &`).

    A process that loads its nodes by name calls this first: a stop asked while a node's module
    compiles (numba's first compile in a fresh clone takes seconds) was a KeyboardInterrupt that the
    compiler's ctypes callback swallowed, and the node ran on until the launcher's SIGTERM."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request_shutdown)


def init(args=None) -> None:
    """rclpy.init without rclpy's signal handlers; SIGINT and SIGTERM set ``SHUTDOWN``."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    catch_stop_signals()


def main_for(node_class: type[PalpationNode], args=None) -> None:
    """Init, build the node, spin it (``spin``), shut down, exit."""
    main_for_all([node_class], args)


def main_for_all(node_classes: list[type[PalpationNode]], args=None) -> None:
    """Refuse nodes that cannot share the process (``composition_refusals``: one line each, exit 2), wait
    for the launcher's go when it holds the process at a start gate (``start_gate``), then init, build the
    nodes in order, spin them together (``spin``), shut down and exit with the nodes'
    highest ``exit_status``. A node's ``start_errors`` (bad input) end the process as one error line, exit 2."""
    refusals = composition_refusals(node_classes)
    if refusals:
        for refusal in refusals:
            print(f"error: {refusal}", file=sys.stderr, flush=True)
        raise SystemExit(2)
    catch_stop_signals()
    # rclpy finds a log line's caller with inspect, whose first lookup maps every loaded module to its
    # file (0.2-0.6 s for a node process's ~1800 modules here, on its first log line): done now, before
    # a launcher's start gate, while the graph's earlier processes start.
    inspect.getframeinfo(inspect.currentframe())
    if not wait_for_turn():  # the launcher stopped before this process's turn: it never joined the graph
        raise SystemExit(0)
    init(args)
    nodes = []
    try:
        for node_class in node_classes:
            try:
                nodes.append(node_class())
            except node_class.start_errors as err:  # a missing bag, an existing output directory...
                rclpy.logging.get_logger(node_name(node_class)).error(str(err))
                raise SystemExit(2) from None
            if SHUTDOWN.is_set():  # asked to stop while starting
                raise SystemExit(0)
    except SystemExit:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        raise
    spin(nodes)
    exit_without_teardown(max(node.exit_status for node in nodes))  # the modules' teardown costs up to 1 s
