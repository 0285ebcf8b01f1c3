"""What a node reports: input monitors, counting publishers, and one /diagnostics status a second.

/diagnostics carries the achieved loop rate and real-time factor (measured, not the target), input
ages, rates, estimated drops and latencies, and what each publisher sent; ``summary()`` is the
``totals:`` line a node logs when it stops (``palpation_ros.graph.logs`` reads it back).
"""
from __future__ import annotations

import math
import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from palpation_ros.graph.diagnostics import status_values
from palpation_ros.graph.latency import LATENCY_BIN_S, LATENCY_BINS, histogram_percentile_ms, histogram_text

OK, WARN, ERROR = 0, 1, 2  # DiagnosticStatus levels (the message field is a byte)
DIAGNOSTICS_PERIOD_S = 1.0


class InputMonitor:
    """Counts one input stream: receive rate, age of the latest message, latency from its stamp.

    Latency (receive wall time − header stamp on this machine's clock) goes into a histogram of
    ``LATENCY_BIN_S`` bins, so its percentiles since start cost nothing to keep. A stamp from the
    other site is on that site's clock: ``received`` takes the offset of its clock (``PeerClockOffset``)
    and, while it is unknown, counts the stamp as ``latency_unknown`` rather than as a latency.
    """

    def __init__(self, name: str, expected_hz: float):
        self.name, self.expected_hz = name, expected_hz
        self.last_receive_s = None
        self.window_count = 0
        self.total = 0
        self.latency_histogram = [0] * (LATENCY_BINS + 1)  # the last bin collects everything above
        self.latency_unknown = 0  # stamps from a clock whose offset was not known yet

    def received(self, stamp_s: float | None = None, clock_offset_s: float | None = 0.0) -> None:
        """A message arrived; ``stamp_s``: its header stamp, on a clock ``clock_offset_s`` ahead of
        this machine's (0: this machine's; None: unknown yet)."""
        now = time.time()
        self.last_receive_s = now
        self.window_count += 1
        self.total += 1
        if stamp_s is None:
            return
        if clock_offset_s is None:
            self.latency_unknown += 1
            return
        latency_s = now - (stamp_s - clock_offset_s)
        self.latency_histogram[min(max(int(latency_s / LATENCY_BIN_S), 0), LATENCY_BINS)] += 1

    def age_s(self, now: float | None = None) -> float:
        """Seconds since the latest message (inf if none yet)."""
        if self.last_receive_s is None:
            return math.inf
        return (time.time() if now is None else now) - self.last_receive_s

    def latency_percentile_ms(self, percent: float) -> float:
        """The latency (ms) below which ``percent`` % of the messages since start arrived; NaN if none."""
        return histogram_percentile_ms(self.latency_histogram, percent)

    def report(self, window_s: float) -> list[KeyValue]:
        rate = self.window_count / window_s
        drop = max(0.0, 1.0 - rate / self.expected_hz) if self.expected_hz > 0 else 0.0
        self.window_count = 0
        return [KeyValue(key=f"{self.name} received", value=str(self.total)),
                KeyValue(key=f"{self.name} rate_hz", value=f"{rate:.1f}"),
                KeyValue(key=f"{self.name} age_ms", value=f"{1e3 * self.age_s():.1f}"),
                KeyValue(key=f"{self.name} rate_shortfall", value=f"{drop:.4f}"),
                KeyValue(key=f"{self.name} latency_p50_ms", value=f"{self.latency_percentile_ms(50):.3f}"),
                KeyValue(key=f"{self.name} latency_p99_ms", value=f"{self.latency_percentile_ms(99):.3f}"),
                KeyValue(key=f"{self.name} latency_unknown", value=str(self.latency_unknown)),
                KeyValue(key=f"{self.name} latency_histogram", value=histogram_text(self.latency_histogram))]


class PeerClockOffset:
    """How far the other site's clock is ahead of this one's (s), as this site's ``site_link`` says in
    /diagnostics (``clock_offset_ms``, from its pings: ``sites/peer_clock.py``); None while unknown.

    ``link_status`` names that status (``robot_link``, ``console_link``); empty: no other site, and
    stamps are on this machine's clock (``offset_s`` 0)."""

    def __init__(self, node: Node, link_status: str):
        self.link_status = link_status
        self.offset_s: float | None = None if link_status else 0.0
        if link_status:
            node.create_subscription(DiagnosticArray, "/diagnostics", self.receive, 10)

    def receive(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self.link_status:
                values = status_values(status)
                known = values.get("offset_known") == "True"
                self.offset_s = 1e-3 * float(values["clock_offset_ms"]) if known else None


class CountingPublisher:
    """A publisher that counts what it sent (reported in /diagnostics as ``published <topic>``)."""

    def __init__(self, node: Node, msg_type, topic: str, qos):
        self.topic = topic
        self.publisher = node.create_publisher(msg_type, topic, qos)
        self.count = 0

    def publish(self, msg) -> None:
        self.publisher.publish(msg)
        self.count += 1


class Diagnostics:
    """Publishes one DiagnosticStatus for the node on /diagnostics every second, and logs the node's
    totals when it stops (``summary()``).

    It reports every CountingPublisher the node holds as an attribute; ``loop``: the node's
    FixedRateLoop, if any; ``extra`` returns more (key, value) pairs; ``level_check`` returns
    (OK/WARN/ERROR, message)."""

    def __init__(self, node: Node, inputs: list[InputMonitor] | None = None, loop=None):
        self.node = node
        self.inputs = inputs or []
        self.loop = loop
        self.publisher = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.extra: Callable[[], list[tuple[str, str]]] | None = None
        self.level_check: Callable[[], tuple[int, str]] | None = None
        self.name = node.get_name()  # of the status
        self._last = time.monotonic()
        node.create_timer(DIAGNOSTICS_PERIOD_S, self.publish)

    def publishers(self) -> list[CountingPublisher]:
        return [value for value in vars(self.node).values() if isinstance(value, CountingPublisher)]

    def publish(self) -> None:
        now = time.monotonic()
        window = max(now - self._last, 1e-6)
        self._last = now
        values: list[KeyValue] = []
        level, message = OK, "ok"
        if self.loop is not None:
            rate, rtf, skipped, tick_us = self.loop.report(window)
            values += [KeyValue(key="loop_rate_hz", value=f"{rate:.1f}"),
                       KeyValue(key="realtime_factor", value=f"{rtf:.3f}"),
                       KeyValue(key="skipped_ticks", value=str(skipped)),
                       KeyValue(key="tick_us_mean", value=f"{tick_us:.1f}")]
            if rate < 0.95 * self.loop.rate_hz:
                level, message = WARN, f"loop at {rate:.0f} Hz of {self.loop.rate_hz:.0f} Hz"
        for monitor in self.inputs:
            values += monitor.report(window)
        values += [KeyValue(key=f"published {pub.topic}", value=str(pub.count)) for pub in self.publishers()]
        if self.extra is not None:
            values += [KeyValue(key=k, value=v) for k, v in self.extra()]
        if self.level_check is not None:
            checked = self.level_check()
            if checked[0] > level:
                level, message = checked
        status = DiagnosticStatus(name=self.name, hardware_id="palpation_ros", level=bytes([level]),
                                  message=message, values=values)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)

    def summary(self) -> str:
        """One log line of totals: messages published per topic and received per input."""
        parts = [f"published {pub.topic}={pub.count}" for pub in self.publishers()]
        parts += [f"received {monitor.name}={monitor.total}" for monitor in self.inputs]
        parts += [f"latency {monitor.name} p50={monitor.latency_percentile_ms(50):.3f}ms "
                  f"p99={monitor.latency_percentile_ms(99):.3f}ms" for monitor in self.inputs]
        if self.loop is not None:
            parts.append(f"ticks={self.loop.ticks} skipped={self.loop.skipped}")
        return "totals: " + ", ".join(parts)
