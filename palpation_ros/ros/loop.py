"""The fixed-rate loop of the physics nodes (arms, skin, heart source) and of the recorder.

``tick()`` runs at ``rate_hz`` on the wall clock. Before each tick the loop takes every message
waiting on its ``poll`` subscriptions and hands it to the subscription's callback; every
``SERVICE_PERIOD_S`` the executor serves the rest (timers, parameter services, other subscriptions).
A late tick is caught up (at most ``max_catch_up_ticks`` back to back), so simulated time keeps pace
with real time; what cannot be caught up is counted as skipped. Before the first tick the loop waits
until the readers it must not start without are matched. Several nodes in one process
(``python -m palpation_ros.nodes``) run their loops together in its one thread (``run_together``).

Why the loop takes its messages itself (``palpation bench messages``; docs/performance.md). A reader
of one 500 Hz stream inside a 1 kHz loop (which a physics node pays for anyway: 0.043 of a core)
used 0.106 of a core taking its messages from the subscription, 0.158 draining rclpy's
EventsExecutor each tick (its public ``spin_until_future_complete`` with a zero timeout) and 0.205
calling the SingleThreadedExecutor's ``spin_once(0)``. The direct take is the project's one private
rclpy call (``take_waiting``); tests/test_nodes.py fails if rclpy changes it.
"""
from __future__ import annotations

import inspect
import time
from typing import Callable

import rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

from palpation_ros.ros.params import declare, node_names
from palpation_ros.ros.process import SHUTDOWN

SETTLE_S = 0.3  # the matched readers must stay matched this long before the first tick
MAX_CATCH_UP = 250  # ticks (0.25 s): these VMs stall a process for up to ~150 ms now and then
WAIT_SPIN_S = 0.02
SERVICE_PERIOD_S = 0.05  # how often the loop lets the executor serve timers and services (20 Hz)


def take_waiting(subscription: Subscription):
    """Every message waiting on ``subscription`` now, as (message, message info) pairs, taken from
    rclpy's subscription handle: the one private rclpy call of the project (see the module's text)."""
    with subscription.handle:
        while (taken := subscription.handle.take_message(subscription.msg_type, subscription.raw)) is not None:
            yield taken


class FixedRateLoop:
    """Calls ``tick()`` at ``rate_hz``.

    ``poll``: the subscriptions whose messages it takes before each tick and hands to their callbacks
    (with the message info when a callback needs two arguments); ``wait_for``: the CountingPublishers
    whose readers must be matched before the first tick (``wait_for_subscribers``)."""

    def __init__(self, node: Node, rate_hz: float, tick: Callable[[], None], poll=(), wait_for=()):
        self.node, self.rate_hz, self.tick = node, rate_hz, tick
        self.poll = list(poll)
        # Nodes of the same process without a loop of their own: the loop takes the messages of
        # their subscriptions too, as they are now (such a node may destroy one it no longer needs).
        self.serves: list[Node] = []
        self.wait_for = list(wait_for)
        self.stop_requested = False  # the caller may end the loop between ticks
        self._wants_info: dict = {}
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
        self.next_tick = 0.0  # time.monotonic() s of the next tick (set when the loop starts)
        self.ticks = 0
        self.skipped = 0
        self.busy_s = 0.0
        self._window_ticks = 0
        self._window_skipped = 0

    def report(self, window_s: float) -> tuple[float, float, int, float]:
        """(achieved rate Hz, real-time factor, ticks skipped, mean tick µs) since the last report."""
        ticks, skipped = self._window_ticks, self._window_skipped
        busy, self.busy_s = self.busy_s, 0.0
        self._window_ticks = self._window_skipped = 0
        return ticks / window_s, ticks * self.period_s / window_s, skipped, 1e6 * busy / max(ticks, 1)

    def take_messages(self) -> int:
        """Hand every waiting message of the polled subscriptions to its callback; returns how many."""
        taken_count = 0
        for subscription in (*self.poll, *(s for node in self.serves for s in node.subscriptions)):
            callback = subscription.callback
            if callback not in self._wants_info:
                required = [p for p in inspect.signature(callback).parameters.values() if p.default is p.empty]
                self._wants_info[callback] = len(required) > 1
            with_info = self._wants_info[callback]
            for message, info in take_waiting(subscription):
                callback(message, info) if with_info else callback(message)
                taken_count += 1
        return taken_count

    def run(self, executor) -> None:
        """Wait for the readers, then tick until shutdown or ``stop_requested``."""
        run_together([self], executor)

    def step(self, now: float) -> None:
        """One tick that is due at ``now``: drop a backlog too long to catch up (counted as skipped),
        take the waiting messages, tick."""
        behind = int((now - self.next_tick) / self.period_s)
        if behind > self.max_catch_up:  # too far behind to catch up: drop the backlog, and count it
            self.skipped += behind - self.max_catch_up
            self._window_skipped += behind - self.max_catch_up
            self.next_tick += (behind - self.max_catch_up) * self.period_s
        start = time.monotonic()
        self.take_messages()
        self.tick()
        self.busy_s += time.monotonic() - start
        self.ticks += 1
        self._window_ticks += 1
        self.next_tick += self.period_s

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


def run_together(loops: list[FixedRateLoop], executor) -> None:
    """Run the loops of one process in its one thread, each at its own rate: wait for each loop's
    readers, then run whichever tick is due first, until shutdown or a loop's ``stop_requested``.
    Every ``SERVICE_PERIOD_S`` the executor serves what the loops do not take (timers, services)."""
    clock = time.monotonic
    for loop in loops:
        loop.wait_for_subscribers(executor)
    start = clock()
    for loop in loops:
        loop.next_tick = start
    serve_at = start + SERVICE_PERIOD_S
    while rclpy.ok() and not SHUTDOWN.is_set() and not any(loop.stop_requested for loop in loops):
        loop = min(loops, key=lambda candidate: candidate.next_tick)
        now = clock()
        if now < loop.next_tick:
            time.sleep(loop.next_tick - now)
            continue
        loop.step(now)
        if now >= serve_at:
            executor.spin_once(timeout_sec=0.0)
            serve_at = now + SERVICE_PERIOD_S
