"""``recorder``: record ROS 2 topics into a rosbag2-compatible MCAP bag (``palpation_ros.bags.BagWriter``).

Discovery: every ``discovery_period_s`` the node lists the graph's topics and subscribes to those
selected (``topics`` list, ``regex`` searched in the name, minus ``exclude``; all topics when both
``topics`` and ``regex`` are empty; hidden topics are never recorded). Each subscription is raw (the
serialized CDR bytes go to the bag untouched) with a QoS adapted to the publishers, as rosbag2 does:
reliable only if every publisher is reliable, transient-local only if every publisher is, and a deep
keep-last history (``queue_depth``, default 1000) so 1 kHz streams do not overflow the reader queue.
The publishers' offered QoS goes into the bag's channel metadata and metadata.yaml.

Each message is written with log time = its DDS reception timestamp (when it reached this reader)
and publish time = its DDS source timestamp (system clock, ns).

Services (std_srvs/Trigger): ``~/pause`` and ``~/resume``; ``~/is_paused`` answers success=True
while paused. Messages received while paused are counted (``paused_dropped``) and not written.

Lost messages: DDS reports those of a stream that never reached this reader (a best-effort sample
dropped on the way; the ``message_lost`` event), and the writer's sequence numbers show the rest (a
reliable writer's history overwritten before this reader had them: ``bags/sequence_gaps.py``). They
are counted per topic (``lost``, ``missing``), logged, and turn /diagnostics to WARN for the second
they happened in. Launched, the graph's Fast DDS profile (config/fastdds.xml) holds what arrives while this process
stalls: stopped for 1.5 s or 1.9 s it lost nothing (docs/performance.md, "A stalled recorder").

A failed write (a full disk, any OSError) stops the recording at once: the bag is cut back to its last
complete write and closed (``BagWriter``, ``BagWriteFailed``), one error names the bag and the free
space left, and /diagnostics turns ERROR at once (``stopped``: "disk full"...; ``free_bytes``), then
every second. The node keeps running, counting what it no longer writes (``write_errors``), so the
launcher and the operator's screen can say so (docs/recording.md, "A full disk").

``/diagnostics`` at 1 Hz: per topic received, written, paused_dropped, lost and the receive rate over
the last second; the bag's path, file count, size and the paused state. metadata.yaml is refreshed at
the same time with what is on disk, so a SIGKILLed recording still lists its files, topics and counts.

Transforms: the graph's /robot_description (std_msgs/String, recorded like any topic) and its joint
states give /tf_static and /tf in the bag (``palpation_ros.robots.transforms.TransformRecorder``: every link of
each arm, posed by pinocchio, at ``tf_rate_hz`` per arm), written here because tf2_msgs has no wheel
for rclpy to publish them with.

Shutdown: SIGINT or SIGTERM stop the spin loop between callbacks (never inside a write); the node
then takes whatever is still queued in its subscriptions, closes the bag (last chunk, summary,
final metadata.yaml) and logs a per-topic summary. Its exit status is 1 if a write failed (then or
before), 0 otherwise.

Messages are taken from the subscriptions by the fixed-rate loop (``palpation_ros/ros/loop.py``)
``take_rate_hz`` times a second (100): one executor wake per message would cost more than the
writing at the teleop graph's ~2700 messages/s, and a 1 kHz loop cost 0.07 of a core more than
100 Hz (docs/performance.md, "The recorder"). Each reader queue holds
``queue_depth`` messages (1000: 2 s of a 500 Hz stream), and the reception timestamp keeps the log
times exact whenever they are taken.
"""
from __future__ import annotations

import re
import time
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from palpation_ros.bags import BagWriteFailed, BagWriter, MessageDefinitionNotFound
from palpation_ros.bags.qos import profile_to_dict
from palpation_ros.bags.sequence_gaps import SequenceGaps
from palpation_ros.bags.tf import header_stamp_ns
from palpation_ros.robots.transforms import TransformRecorder
from palpation_ros.ros.diagnostics import ERROR, OK, WARN
from palpation_ros.ros.loop import FixedRateLoop
from palpation_ros.ros.messages import message_class
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import declare
from palpation_ros.ros.process import main_for

MAX_INT64 = 2**63 - 1
DRAIN_IDLE_S = 0.1  # at shutdown: stop taking queued messages once none arrived for this long
DRAIN_MAX_S = 2.0


def is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


@dataclass
class TopicStats:
    type: str
    received: int = 0
    written: int = 0
    paused_dropped: int = 0
    write_errors: int = 0  # not in the bag as a write failed: its unwritten chunk's, its own, all after
    lost: int = 0  # never reached this reader (DDS's message_lost event)
    missing: SequenceGaps = field(default_factory=SequenceGaps)  # skipped in its one writer's numbers
    one_writer: bool = True  # the numbers are followed only then (several writers' interleave)
    window_received: int = 0
    window_lost: int = 0  # in the last second: lost, and missing by the numbers


class Recorder(PalpationNode):
    solo_reason = ("it is stopped after the nodes it records, so that the bag has their last messages, and its "
                   "writes to disk must not hold up their loops")
    start_errors = (ValueError, OSError)  # a bad parameter, an existing output directory...

    def __init__(self):
        super().__init__("recorder")
        stamp = time.strftime("%Y_%m_%d-%H_%M_%S")
        self.output = declare(self, "output", f"bags/rosbag2_{stamp}",
                              "bag directory to create (metadata.yaml + <name>_<i>.mcap); must not exist")
        self.topic_list = declare(self, "topics", [], "topics to record (exact names); empty with an empty "
                                  "regex = every topic")
        self.regex = declare(self, "regex", "", "also record topics whose name matches this regular expression "
                             "(re.search)")
        self.exclude = declare(self, "exclude", "", "never record topics whose name matches this regular "
                               "expression (re.search); empty = exclude nothing")
        self.compression = declare(self, "compression", "zstd", "MCAP chunk compression", choices="zstd|lz4|none")
        self.chunk_size = declare(self, "chunk_size_bytes", 1024 * 1024,
                                  "uncompressed bytes per MCAP chunk; a chunk reaches the disk when full, so "
                                  "this bounds what a crash can lose", 1024, 1 << 30)
        self.max_bag_size = declare(self, "max_bag_size_bytes", 0,
                                    "split to a new .mcap once the current one holds this many bytes (0 = no split)",
                                    0, MAX_INT64)
        self.max_bag_duration = declare(self, "max_bag_duration_s", 0.0,
                                        "split to a new .mcap once the current one spans this long (0 = no split)",
                                        0.0, 1e7)
        self.discovery_period = declare(self, "discovery_period_s", 1.0,
                                        "how often to look for new topics", 0.05, 60.0)
        self.queue_depth = declare(self, "queue_depth", 1000,
                                   "keep-last depth of each subscription's reader queue", 1, 100000)
        take_rate_hz = declare(self, "take_rate_hz", 100.0, "how often the waiting messages are taken from the "
                               "reader queues and written (Hz)", 1.0, 1000.0)
        tf_rate_hz = declare(self, "tf_rate_hz", 125.0, "/tf messages per arm per second of joint-state time, "
                             "from /robot_description and the joint states (0 = no /tf)", 0.0, 1000.0)
        if self.compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression must be zstd, lz4 or none, not {self.compression!r}")
        self._regex = re.compile(self.regex) if self.regex else None
        self._exclude = re.compile(self.exclude) if self.exclude else None

        self.writer = BagWriter(self.output, compression=self.compression, chunk_size=self.chunk_size,
                                max_file_size=self.max_bag_size, max_file_duration_s=self.max_bag_duration,
                                custom_data={"recorded_by": "palpation_ros recorder"})
        self.transforms = TransformRecorder(self.writer, tf_rate_hz) if tf_rate_hz > 0 else None
        self.stats: dict[str, TopicStats] = {}
        self.subscriptions_by_topic = {}
        self.ignored: dict[str, str] = {}
        self.paused = False
        self.closed = False
        self.failure: BagWriteFailed | None = None  # the write that stopped the recording
        self.failed_after_s = 0.0
        self.started = time.monotonic()
        self._last_diag = time.monotonic()

        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_service(Trigger, "~/is_paused", self._on_is_paused)
        self.status_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.loop = FixedRateLoop(self, take_rate_hz, lambda: None)
        self.create_timer(self.discovery_period, self.discover)
        self.create_timer(1.0, self._publish_diagnostics)
        self.discover()
        self.get_logger().info(f"recording to {self.output} ({self.compression}, chunks of {self.chunk_size} B)")

    # -- discovery -------------------------------------------------------------------------------
    def wanted(self, topic: str) -> bool:
        if is_hidden(topic):
            return False
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if not self.topic_list and self._regex is None:
            return True
        return topic in self.topic_list or (self._regex is not None and bool(self._regex.search(topic)))

    def subscription_qos(self, topic: str):
        """(QoS to subscribe with, offered profiles as dicts) adapted to the topic's publishers."""
        infos = self.get_publishers_info_by_topic(topic)
        profiles = [info.qos_profile for info in infos]
        reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
        latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        return qos, [profile_to_dict(p) for p in profiles]

    def discover(self) -> None:
        if self.closed or self.failure is not None:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscriptions_by_topic or topic in self.ignored or not self.wanted(topic):
                continue
            if len(types) != 1:
                self._ignore(topic, f"it has {len(types)} types ({', '.join(types)})")
                continue
            type_name = types[0]
            qos, offered = self.subscription_qos(topic)
            if not offered:
                continue  # no publisher yet: the QoS cannot be adapted; look again next period
            try:
                msg_type = message_class(type_name)
                self.writer.add_topic(topic, type_name, offered)
            except (ImportError, AttributeError, ValueError, MessageDefinitionNotFound) as err:
                self._ignore(topic, f"type {type_name} is not usable here: {err}")
                continue
            self.stats[topic] = TopicStats(type=type_name, one_writer=len(offered) == 1)
            events = SubscriptionEventCallbacks(message_lost=lambda event, name=topic: self._on_lost(name, event))
            self.subscriptions_by_topic[topic] = self.create_subscription(
                msg_type, topic, lambda data, info, name=topic: self._on_message(name, data, info), qos, raw=True,
                event_callbacks=events)
            self.loop.poll.append(self.subscriptions_by_topic[topic])
            self.get_logger().info(
                f"subscribed to {topic} [{type_name}] ({qos.reliability.name.lower()}, "
                f"{qos.durability.name.lower()}, {len(offered)} publisher(s))")

    def _ignore(self, topic: str, reason: str) -> None:
        self.ignored[topic] = reason
        self.get_logger().warning(f"not recording {topic}: {reason}")

    # -- messages --------------------------------------------------------------------------------
    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        """Log time: when it reached this reader; publish time: when its publisher sent it (the DDS
        reception and source timestamps; rosbag2 records the latter as send_timestamp). Neither is
        blurred by when this process gets to take the message."""
        received_ns = info.get("received_timestamp") or time.time_ns()
        sent_ns = info.get("source_timestamp") or received_ns
        stats = self.stats[topic]
        stats.received += 1
        stats.window_received += 1
        skipped = stats.missing.add(info.get("publication_sequence_number")) if stats.one_writer else 0
        if skipped:
            stats.window_lost += skipped
            self.get_logger().warning(f"{topic}: {skipped} messages of its writer never reached the recorder "
                                      f"({stats.missing.missing} in all)", throttle_duration_sec=1.0)
        if self.failure is not None:
            stats.write_errors += 1
            return
        if self.paused or self.closed:
            stats.paused_dropped += 1
            return
        try:
            self.writer.write(topic, data, received_ns, sent_ns)
        except BagWriteFailed as err:
            stats.write_errors += 1
            self._stop_recording(err)
            return
        stats.written += 1
        if self.transforms is not None:
            self._record_transforms(topic, stats.type, data, received_ns)

    def _on_lost(self, topic: str, event) -> None:
        stats = self.stats[topic]
        stats.lost += event.total_count_change
        stats.window_lost += event.total_count_change
        self.get_logger().warning(f"{topic}: {event.total_count_change} messages lost before they reached the "
                                  f"recorder ({stats.lost} in all)", throttle_duration_sec=1.0)

    def _record_transforms(self, topic: str, type_name: str, data: bytes, received_ns: int) -> None:
        try:
            if topic == "/robot_description":
                self.transforms.set_description(deserialize_message(data, String).data, received_ns)
                self.get_logger().info("recording /tf_static and /tf from /robot_description and the joint states")
            elif type_name == "sensor_msgs/msg/JointState" and self.transforms.due(topic, data):
                msg = deserialize_message(data, JointState)
                self.transforms.write(msg.name, msg.position, header_stamp_ns(data), received_ns)
        except BagWriteFailed as err:
            self._stop_recording(err)
        except (ValueError, OSError) as err:  # a bad description: record without transforms, say why
            self.get_logger().error(f"no /tf from {topic}: {err}", throttle_duration_sec=5.0)

    def _stop_recording(self, err: BagWriteFailed) -> None:
        """The bag could not be written (the writer has stopped it where it is whole): say so once, and
        on /diagnostics at once rather than at the next second."""
        self.failure, self.failed_after_s = err, time.monotonic() - self.started
        for topic, s in self.stats.items():  # the chunk that did not reach the disk was not written after all
            on_disk = self.writer.topics[topic].durable_count
            s.write_errors += s.written - on_disk
            s.written = on_disk
        self.get_logger().error(f"recording stopped after {self.failed_after_s:.1f} s: {err}; the bag keeps what "
                                "was written before (to its last complete chunk); this node now counts what it "
                                "does not write")
        self._publish_diagnostics()

    # -- services --------------------------------------------------------------------------------
    def _on_pause(self, request, response):
        response.success, response.message = True, "already paused" if self.paused else "paused"
        if not self.paused:
            self.paused = True
            self.get_logger().info("recording paused")
        return response

    def _on_resume(self, request, response):
        response.success, response.message = True, "resumed" if self.paused else "not paused"
        if self.paused:
            self.paused = False
            self.get_logger().info("recording resumed")
        return response

    def _on_is_paused(self, request, response):
        response.success, response.message = self.paused, "paused" if self.paused else "recording"
        return response

    # -- diagnostics -----------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        if self.closed:
            return
        now = time.monotonic()
        window = max(now - self._last_diag, 1e-6)
        self._last_diag = now
        if self.failure is None:
            try:
                self.writer.update_metadata()
            except BagWriteFailed as err:
                self._stop_recording(err)  # which publishes this status
                return
        values = [KeyValue(key="bag", value=str(self.output)),
                  KeyValue(key="paused", value=str(self.paused).lower()),
                  KeyValue(key="stopped", value="" if self.failure is None else self.failure.reason),
                  KeyValue(key="files", value=str(len(self.writer.relative_file_paths))),
                  KeyValue(key="topics", value=str(len(self.stats)))]
        errors = lost = 0
        for topic, s in sorted(self.stats.items()):
            s.one_writer = self.count_publishers(topic) == 1
            if not s.one_writer:
                s.missing.restart()
            values += [KeyValue(key=f"{topic} received", value=str(s.received)),
                       KeyValue(key=f"{topic} written", value=str(s.written)),
                       KeyValue(key=f"{topic} paused_dropped", value=str(s.paused_dropped)),
                       KeyValue(key=f"{topic} lost", value=str(s.lost)),
                       KeyValue(key=f"{topic} missing", value=str(s.missing.missing)),
                       KeyValue(key=f"{topic} rate_hz", value=f"{s.window_received / window:.1f}")]
            if s.write_errors:
                values.append(KeyValue(key=f"{topic} write_errors", value=str(s.write_errors)))
            errors += s.write_errors
            lost += s.window_lost
            s.window_received = s.window_lost = 0
        level, message = OK, f"recording {len(self.stats)} topics"
        if self.paused:
            level, message = WARN, "paused"
        if lost:
            level, message = WARN, f"{lost} messages lost before they reached the recorder in the last second"
        if self.failure is not None:
            free = self.failure.free_bytes
            values.append(KeyValue(key="free_bytes", value="" if free is None else str(free)))
            level, message = ERROR, f"recording stopped: {self.failure}; {errors} messages not in it"
        status = DiagnosticStatus(level=bytes([level]), name="recorder", message=message,
                                  hardware_id="palpation_ros", values=values)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.status_publisher.publish(array)

    # -- shutdown --------------------------------------------------------------------------------
    @property
    def exit_status(self) -> int:
        return 1 if self.failure is not None else 0  # the bag lacks what came after its failure

    def total_received(self) -> int:
        return sum(s.received for s in self.stats.values())

    def on_shutdown(self) -> None:
        """Write what is still queued in the subscriptions (the context still serves)."""
        deadline = time.monotonic() + DRAIN_MAX_S
        idle_since = time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - idle_since < DRAIN_IDLE_S:
            if self.loop.take_messages():
                idle_since = time.monotonic()
            else:
                time.sleep(0.005)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self.writer.close()
        except BagWriteFailed as err:  # the last chunk or the summary did not fit
            self._stop_recording(err)
        for topic, s in sorted(self.stats.items()):
            self.get_logger().info(
                f"{topic}: received {s.received}, written {s.written}, dropped while paused {s.paused_dropped}, "
                f"lost before the recorder {s.lost}, missing from its writer's numbers {s.missing.missing}"
                + (f", write errors {s.write_errors}" if s.write_errors else ""))
        if self.transforms is not None:
            self.get_logger().info(f"/tf: written {self.transforms.written} (from /robot_description and the joint states)")
        written = sum(s.written for s in self.stats.values())
        stopped = "" if self.failure is None else f"; stopped after {self.failed_after_s:.1f} s: {self.failure}"
        self.get_logger().info(
            f"bag closed: {self.output} ({written} messages, {len(self.writer.relative_file_paths)} file(s), "
            f"{time.monotonic() - self.started:.1f} s{stopped})")


def main(args=None) -> None:
    main_for(Recorder, args)


if __name__ == "__main__":
    main()
