"""``bag_player``: republish a rosbag2 MCAP bag onto its topics with the recorded timing.

Reads the bag with ``palpation_ros.bags.BagReader`` (split files in order; a crash-truncated file up
to its last finished chunk) and publishes the raw CDR bytes (``Publisher.publish(bytes)`` publishes a
serialized message as is), message ``i`` at ``start + (t_i - t_0) / rate`` on the wall clock, where
``t`` is the recorded log (receive) time and ``t_0`` the first log time at or after
``start_offset_s``.

Publishers use the recorded type and the QoS the original publishers offered (the channel
metadata's ``offered_qos_profiles``), as rosbag2 adapts it: reliability, durability, liveliness,
deadline and lifespan of the first recorded profile, when all recorded profiles agree on them, and a
keep-last history of at least 10 (the recorded depth for transient-local topics, so late joiners get
what the original latched); otherwise, or when nothing was recorded, reliable keep-last 10.

Parameters: ``bag``, ``rate``, ``loop``, ``topics`` (empty = all), ``start_offset_s``, ``progress``
(a tqdm bar on stderr), ``delay_s`` (wait before the first message) and ``wait_for_subscribers_s``
(wait up to this long until every publisher has a subscriber; 0 = do not wait). The node exits when
the bag is done (unless ``loop``) and logs how many messages it published per topic.
"""
from __future__ import annotations

import sys
import time

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from palpation_ros.bags import BagReader
from palpation_ros.bags.qos import time_ns
from palpation_ros.ros.messages import message_class
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import declare
from palpation_ros.ros.process import SHUTDOWN, main_for

DEFAULT_DEPTH = 10


def _policy(enum, value: str):
    try:
        return enum[value.upper()]
    except KeyError:
        raise ValueError(f"unknown {enum.__name__} {value!r}") from None


def playback_qos(profiles: list[dict]) -> QoSProfile:
    """The QoS to offer for a topic recorded with these offered profiles (rosbag2's adaptation)."""
    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEFAULT_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    if not profiles:
        return default
    keys = ("reliability", "durability", "liveliness", "deadline", "liveliness_lease_duration")
    if any(tuple(str(p[k]) for k in keys) != tuple(str(profiles[0][k]) for k in keys) for p in profiles):
        return default
    p = profiles[0]
    try:
        durability = _policy(DurabilityPolicy, p["durability"])
        depth = int(p["depth"]) if durability == DurabilityPolicy.TRANSIENT_LOCAL else max(int(p["depth"]), DEFAULT_DEPTH)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1),
            reliability=_policy(ReliabilityPolicy, p["reliability"]), durability=durability,
            deadline=Duration(nanoseconds=time_ns(p["deadline"])),
            lifespan=Duration(nanoseconds=time_ns(p["lifespan"])),
            liveliness=_policy(LivelinessPolicy, p["liveliness"]),
            liveliness_lease_duration=Duration(nanoseconds=time_ns(p["liveliness_lease_duration"])),
            avoid_ros_namespace_conventions=bool(p["avoid_ros_namespace_conventions"]))
    except (KeyError, ValueError, TypeError):
        return default


class BagPlayer(PalpationNode):
    solo_reason = "its paced playback holds the process's thread (it sleeps until each message is due)"
    start_errors = (ValueError, OSError)  # a missing or corrupt bag, a bad parameter

    def __init__(self):
        super().__init__("bag_player")
        self.bag = declare(self, "bag", "", "bag directory (metadata.yaml + .mcap files) or one .mcap file")
        self.rate = declare(self, "rate", 1.0, "playback speed factor (2.0 = twice as fast)", 0.01, 100.0)
        self.repeat = declare(self, "loop", False, "start again from the beginning when the bag ends")
        self.topic_filter = declare(self, "topics", [], "topics to publish (empty = all)")
        self.start_offset_s = declare(self, "start_offset_s", 0.0, "skip this many seconds from the bag's start",
                                      0.0, 1e7)
        self.progress = declare(self, "progress", False, "show a tqdm progress bar on stderr")
        self.delay_s = declare(self, "delay_s", 0.0, "wait this long after creating the publishers", 0.0, 3600.0)
        self.wait_for_subscribers_s = declare(
            self, "wait_for_subscribers_s", 0.0,
            "before playing, wait up to this long until every publisher has a subscriber (0 = do not wait)",
            0.0, 3600.0)
        if not self.bag:
            raise ValueError("parameter 'bag' is required (-p bag:=PATH)")
        if self.rate <= 0:
            raise ValueError(f"rate must be > 0 (got {self.rate})")
        self.reader = BagReader(self.bag)
        for path, problem in self.reader.truncated_files.items():
            self.get_logger().warning(f"{path}: {problem}; playing what is complete")
        self.topic_infos = {name: t for name, t in self.reader.topics().items()
                            if not self.topic_filter or name in self.topic_filter}
        missing = [t for t in self.topic_filter if t not in self.reader.topics()]
        if missing:
            self.get_logger().warning(f"not in the bag: {', '.join(missing)}")
        self.publishers_by_topic = {}
        for name, topic in sorted(self.topic_infos.items()):
            try:
                msg_type = message_class(topic.type)
            except (ImportError, AttributeError, ValueError) as err:
                self.get_logger().warning(f"not playing {name}: type {topic.type} is not installed ({err})")
                continue
            qos = playback_qos(topic.offered_qos_profiles)
            self.publishers_by_topic[name] = self.create_publisher(msg_type, name, qos)
            self.get_logger().info(f"publishing {name} [{topic.type}] ({qos.reliability.name.lower()}, "
                                   f"{qos.durability.name.lower()}, depth {qos.depth})")
        self.published = {name: 0 for name in self.publishers_by_topic}
        self.first_publish_s = None
        self.last_publish_s = None
        self.task = self.play

    def wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.wait_for_subscribers_s
        while not SHUTDOWN.is_set() and time.monotonic() < deadline:
            waiting = [n for n, p in self.publishers_by_topic.items() if p.get_subscription_count() == 0]
            if not waiting:
                return
            time.sleep(0.02)
        waiting = [n for n, p in self.publishers_by_topic.items() if p.get_subscription_count() == 0]
        if waiting:
            self.get_logger().warning(f"no subscriber yet on {', '.join(waiting)}; playing anyway")

    def _sleep_until(self, target: float) -> None:
        while not SHUTDOWN.is_set():
            left = target - time.monotonic()
            if left <= 0:
                return
            time.sleep(left)

    def play_once(self) -> int:
        """Publish the bag once with the recorded timing; the number of messages published."""
        topics = sorted(self.publishers_by_topic)
        counts = self.reader.message_counts()
        total = sum(counts.get(t, 0) for t in topics)
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="msg", file=sys.stderr, desc=str(self.bag), dynamic_ncols=True)
        count = 0
        bag_start = self.reader.start_ns()  # the offset counts from the bag's start, as in rosbag2
        start_at = None if bag_start is None else bag_start + int(self.start_offset_s * 1e9)
        start_ns = wall_start = None
        try:
            for message in self.reader.messages(topics=topics, start_ns=start_at):
                if SHUTDOWN.is_set():
                    break
                if start_ns is None:
                    start_ns, wall_start = message.log_time_ns, time.monotonic()
                self._sleep_until(wall_start + (message.log_time_ns - start_ns) / 1e9 / self.rate)
                if SHUTDOWN.is_set():
                    break
                self.publishers_by_topic[message.topic].publish(message.data)
                now = time.monotonic()
                self.first_publish_s = now if self.first_publish_s is None else self.first_publish_s
                self.last_publish_s = now
                self.published[message.topic] += 1
                count += 1
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return count

    def play(self) -> None:
        """The node's task: wait as asked, play the bag (again while ``loop``), log what was published."""
        if self.wait_for_subscribers_s > 0:
            self.wait_for_subscribers()
        if self.delay_s > 0:
            self._sleep_until(time.monotonic() + self.delay_s)
        rounds = 0
        while not SHUTDOWN.is_set():
            published = self.play_once()
            rounds += 1
            if not self.repeat or published == 0:
                break
        span = (self.last_publish_s - self.first_publish_s) if self.first_publish_s is not None else 0.0
        for topic, n in sorted(self.published.items()):
            self.get_logger().info(f"{topic}: published {n}")
        self.get_logger().info(f"played {sum(self.published.values())} messages in {span:.3f} s "
                               f"(rate {self.rate:g}, {rounds} round(s))"
                               + (" — stopped early" if SHUTDOWN.is_set() else ""))
        # Give reliable subscribers a moment to take the last messages before the publishers go.
        time.sleep(0.2)


def main(args=None) -> None:
    main_for(BagPlayer, args)


if __name__ == "__main__":
    main()
