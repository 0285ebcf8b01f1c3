"""What is still missing for a node of the launched graph to count as started (``palpation launch``)."""
from __future__ import annotations

import os

import rclpy
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from palpation_ros.graph.scenarios import RECORDER
from palpation_ros.ros.messages import message_class
from palpation_ros.ros.qos import profile
from palpation_ros.ros.tool_node import TOOL_NODE, ToolNode


class GraphMismatch(RuntimeError):
    """A node publishes a topic with another QoS than the scenario's table says."""


class GraphProbe(ToolNode):
    """A hidden rclpy node that answers "what is still missing for this node to count as started?".

    When recording, it first offers a placeholder publisher (same type and QoS as the node's, never
    publishing) on every topic of the scenario, so the recorder, which subscribes to a topic once it has
    a publisher, is subscribed to all of them before any node starts: a stream is then recorded from
    the moment its publisher matches, as any other subscriber gets it. The placeholders go once the
    graph has started (``close``).
    """

    def __init__(self, topics: dict[str, tuple[str, str]], recording: bool):
        super().__init__(f"{TOOL_NODE}_{os.getpid()}")
        self.topics, self.recording = topics, recording
        self.placeholders = {}
        self.arrived: dict[str, int] = {}  # messages seen on the topics a node must have flowing
        if recording:
            for topic, (type_name, qos) in topics.items():
                self.placeholders[topic] = self.node.create_publisher(message_class(type_name), topic, profile(qos))

    def _publishers(self, topic: str) -> list:
        """The topic's publishers, without any launcher's placeholders (this one's or a peer site's)."""
        return [i for i in self.node.get_publishers_info_by_topic(topic) if not i.node_name.startswith(TOOL_NODE)]

    def _flowing(self, topic: str) -> bool:
        """Whether a message of ``topic`` has arrived (it subscribes at the first ask)."""
        if topic not in self.arrived:
            self.arrived[topic] = 0
            self.node.create_subscription(message_class(self.topics[topic][0]), topic,
                                          lambda _, t=topic: self.arrived.__setitem__(t, self.arrived[t] + 1),
                                          profile(self.topics[topic][1]))
        rclpy.spin_once(self.node, timeout_sec=0.0, executor=self.executor)
        return self.arrived[topic] > 0

    def peer_missing(self, wanted, site: str, peer: str) -> list[str]:
        """What of the other site (``wanted``: a graph.sites.PeerTopics) is not seen yet, naming it."""
        where = f"from the {site} site at {peer}"
        return ([f"{topic}: no publisher seen yet {where}" for topic in wanted.published if not self._publishers(topic)]
                + [f"{topic}: no message yet {where}" for topic in wanted.flows if not self._flowing(topic)])

    def _recorder_subscribed(self, topic: str) -> bool:
        return any(info.node_name == RECORDER for info in self.node.get_subscriptions_info_by_topic(topic))

    def _checkprofile(self, topic: str, infos) -> None:
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

        wanted = profile(self.topics[topic][1])
        for info in infos:
            q = info.qos_profile
            if q.reliability != wanted.reliability or (
                    (q.durability == DurabilityPolicy.TRANSIENT_LOCAL) != (wanted.durability == DurabilityPolicy.TRANSIENT_LOCAL)):
                raise GraphMismatch(
                    f"{info.node_name} publishes {topic} {ReliabilityPolicy(q.reliability).name.lower()}/"
                    f"{DurabilityPolicy(q.durability).name.lower()}, but palpation_ros.graph.scenarios.TOPICS "
                    f"says '{self.topics[topic][1]}' ({wanted.reliability.name.lower()}/"
                    f"{wanted.durability.name.lower()}): fix the table")

    def missing(self, spec) -> list[str]:
        if spec.name == RECORDER:
            if RECORDER not in self.node.get_node_names():
                return ["the recorder node is not in the ROS graph yet"]
            return [f"{topic}: the recorder has not subscribed yet" for topic in self.placeholders
                    if not self._recorder_subscribed(topic)]
        out = [f"{topic}: no message yet (published by {spec.name} once it runs)"
               for topic in spec.flows if not self._flowing(topic)]
        for topic in spec.publishes:
            infos = self._publishers(topic)
            if not infos:
                out.append(f"{topic}: no publisher yet (published by {spec.name})")
                continue
            if self.recording:
                self._checkprofile(topic, infos)
                if not self._recorder_subscribed(topic):
                    out.append(f"{topic}: the recorder has not subscribed yet (published by {spec.name})")
        return out

    def close(self) -> None:
        for publisher in self.placeholders.values():
            self.node.destroy_publisher(publisher)
        self.placeholders = {}
        super().close()
