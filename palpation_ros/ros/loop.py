"""The fixed-rate loop of the physics nodes (arms, skin, heart source), on rclpy's public API.

``tick()`` runs from a timer of the node's executor at ``rate_hz`` on the wall clock; messages are
handled by their subscriptions' callbacks between ticks, as the executor dispatches them. A late tick
is caught up (at most ``max_catch_up_ticks`` back to back), so simulated time keeps pace with real
time; what cannot be caught up is counted as skipped. Before the first tick the loop waits until the
readers it must not start without are matched.
"""
from __future__ import annotations

import os
import time
from typing import Callable

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node

from palpation_ros.ros.params import declare, node_names
from palpation_ros.ros.process import SHUTDOWN

SETTLE_S = 0.3  # the matched readers must stay matched this long before the first tick
MAX_CATCH_UP = 250  # ticks (0.25 s): these VMs stall a process for up to ~150 ms now and then
WAIT_SPIN_S = 0.02


class FixedRateLoop:
    """Calls ``tick()`` at ``rate_hz``; ``wait_for``: the CountingPublishers whose readers must be
    matched before the first tick (``wait_for_subscribers``)."""

    def __init__(self, node: Node, rate_hz: float, tick: Callable[[], None], wait_for=()):
        self.node, self.rate_hz, self.tick = node, rate_hz, tick
        self.wait_for = list(wait_for)
        self.nice = node.declare_parameter("loop_nice", 0, ParameterDescriptor(
            description="scheduling nice value of this process's threads, -20..19 (below 0 needs root or "
                        "CAP_SYS_NICE): a busy machine then serves the loop first",
            integer_range=[IntegerRange(from_value=-20, to_value=19, step=1)], read_only=True)).value
        self.realtime_priority = node.declare_parameter("loop_realtime_priority", 0, ParameterDescriptor(
            description="SCHED_FIFO priority of this process's threads, 1..98, 0 = the normal scheduler "
                        "(needs root or CAP_SYS_NICE): a woken loop then preempts every normal process "
                        "at once instead of waiting for its time slice",
            integer_range=[IntegerRange(from_value=0, to_value=98, step=1)], read_only=True)).value
        self.max_catch_up = declare(node, "max_catch_up_ticks", MAX_CATCH_UP,
                                    "after a stall, at most this many late ticks are run back to back; the rest "
                                    "of the backlog is dropped and counted as skipped (0 = never catch up)", 0, 10000)
        if self.wait_for:
            self.wait_timeout_s = declare(node, "wait_for_subscribers_s", 5.0,
                                          "before the first tick, wait this long at most for the state topics' "
                                          "subscribers (s)")
            self.wait_for_nodes = node_names(declare(
                node, "wait_for_subscriber_nodes", "",
                "comma-separated nodes whose subscriptions to every state topic must be matched before the "
                "first tick (the launcher names the recorder)"))
            self.wait_for_consumers = node_names(declare(
                node, "wait_for_consumer_nodes", "",
                "comma-separated nodes that must have a matched subscription to at least one of the state "
                "topics before the first tick (the teleop scenario names the leader's consumers)"))
        self.period_s = 1.0 / rate_hz
        self.ticks = 0
        self.skipped = 0
        self.busy_s = 0.0
        self._window_ticks = 0
        self._window_skipped = 0
        self._start_s = None
        self.timer = None

    def report(self, window_s: float) -> tuple[float, float, int, float]:
        """(achieved rate Hz, real-time factor, ticks skipped, mean tick µs) since the last report."""
        ticks, skipped = self._window_ticks, self._window_skipped
        busy, self.busy_s = self.busy_s, 0.0
        self._window_ticks = self._window_skipped = 0
        return ticks / window_s, ticks * self.period_s / window_s, skipped, 1e6 * busy / max(ticks, 1)

    def start(self, executor) -> None:
        """Apply the priority, wait for the readers, then start ticking from the executor's timer."""
        self.set_priority()
        self.wait_for_subscribers(executor)
        self._start_s = time.monotonic()
        self.timer = self.node.create_timer(self.period_s, self._on_timer)

    def _on_timer(self) -> None:
        """Run every tick due by now: tick k is due at start + k × period."""
        start = time.monotonic()
        due = int((start - self._start_s) / self.period_s) + 1 - self.ticks - self.skipped
        if due > 1 + self.max_catch_up:  # too far behind to catch up: drop the backlog, and count it
            dropped = due - 1 - self.max_catch_up
            self.skipped += dropped
            self._window_skipped += dropped
            due -= dropped
        for _ in range(due):
            if SHUTDOWN.is_set():
                break
            self.tick()
            self.ticks += 1
            self._window_ticks += 1
        self.busy_s += time.monotonic() - start

    def wait_for_subscribers(self, executor) -> None:
        """Before the first tick: wait until every subscriber the graph knows of on the ``wait_for``
        publishers' topics is matched (steady for ``SETTLE_S``), the ``wait_for_nodes`` among them on
        every topic and each of the ``wait_for_consumers`` on one at least, or ``wait_timeout_s`` has
        passed, so that a recorder or consumer started earlier gets the stream from its first message.

        Naming the consumers matters under load: the graph may know only the recorder when it matches,
        and a follower discovered 0.8 s later missed the start of a demonstration (30 mm behind)."""
        if not self.wait_for:
            return
        deadline = time.monotonic() + self.wait_timeout_s
        steady_since = None
        while time.monotonic() < deadline and not SHUTDOWN.is_set():
            # One graph query per topic: every subscription the graph knows of, with its node's name.
            known = {pub.topic: self.node.get_subscriptions_info_by_topic(pub.topic) for pub in self.wait_for}
            readers = {topic: {info.node_name for info in infos} for topic, infos in known.items()}
            matched = (all(0 < pub.publisher.get_subscription_count() >= len(known[pub.topic])
                           and set(self.wait_for_nodes) <= readers[pub.topic] for pub in self.wait_for)
                       and set(self.wait_for_consumers) <= set().union(*readers.values()))
            steady_since = (steady_since or time.monotonic()) if matched else None
            if steady_since is not None and time.monotonic() - steady_since >= SETTLE_S:
                return
            executor.spin_once(timeout_sec=WAIT_SPIN_S)
        if not SHUTDOWN.is_set():
            self.node.get_logger().info(f"no subscriber matched on every state topic after {self.wait_timeout_s} s: "
                                        "starting anyway")

    def set_priority(self) -> None:
        """Apply ``loop_nice`` and ``loop_realtime_priority`` to every thread of the process (the DDS
        threads that carry the loop's messages too: Linux schedules each thread on its own, and threads
        started later inherit their creator's policy).

        A real-time loop that cannot keep up would hold its core; the catch-up limit bounds a burst to
        ``max_catch_up_ticks``, and the kernel's real-time throttling (sched_rt_runtime_us, 95 % by
        default) keeps a share for everything else."""
        threads = [int(t) for t in os.listdir("/proc/self/task")]
        if self.nice != 0:
            try:
                for thread in threads:
                    os.setpriority(os.PRIO_PROCESS, thread, self.nice)
            except (OSError, AttributeError) as err:
                self.node.get_logger().warn(f"loop_nice {self.nice} not applied ({err}): running at the default priority")
        if self.realtime_priority > 0:
            try:
                for thread in threads:
                    os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(self.realtime_priority))
            except (OSError, AttributeError) as err:
                self.node.get_logger().warn(f"loop_realtime_priority {self.realtime_priority} not applied ({err}): "
                                            "running under the normal scheduler")
