"""The ROS layer over real DDS: the fixed-rate loop's one private rclpy call, and the QoS table."""
import os
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from palpation_ros.ros.loop import FixedRateLoop, take_waiting
from palpation_ros.ros.messages import joint_state_msg, read_joint_state, time_msg
from palpation_ros.ros.qos import STATE_QOS, STATE_READER_QOS, profile
from palpation_ros.topics import QOS, TOPICS

from domains import domain_id


@pytest.fixture(scope="module")
def node():
    os.environ["ROS_DOMAIN_ID"] = str(domain_id(__name__))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rclpy.init()
    node = rclpy.create_node("ros_layer_probe")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_take_waiting_still_takes_messages_with_their_info(node):
    """rclpy's subscription handle still has ``take_message(type, raw)`` returning (message, info)
    with the DDS source timestamp, and None once empty: if a release changes it, this fails."""
    publisher = node.create_publisher(JointState, "/probe/joint_states", STATE_QOS)
    subscription = node.create_subscription(JointState, "/probe/joint_states", lambda _: None, STATE_READER_QOS)
    deadline = time.monotonic() + 10
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    q = np.linspace(0.1, 0.7, 7)
    sent_ns = time.time_ns()
    for k in range(5):
        publisher.publish(joint_state_msg(time_msg(k + 1.0), q + k, -q, q))
    taken = []
    while len(taken) < 5 and time.monotonic() < deadline:
        taken += list(take_waiting(subscription))
        time.sleep(0.01)
    assert len(taken) == 5
    for k, (message, info) in enumerate(taken):
        np.testing.assert_allclose(read_joint_state(message)[0], q + k)
        assert message.header.stamp.sec == k + 1
        assert abs(info["source_timestamp"] - sent_ns) < 5e9
    assert list(take_waiting(subscription)) == []


def test_the_loop_hands_polled_messages_to_their_callbacks_before_each_tick(node):
    publisher = node.create_publisher(JointState, "/probe/polled", STATE_QOS)
    received, infos, ticks_at_receive = [], [], []
    plain = node.create_subscription(JointState, "/probe/polled", received.append, STATE_READER_QOS)
    with_info = node.create_subscription(JointState, "/probe/polled", lambda m, info: infos.append(info),
                                         STATE_READER_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def tick():
        ticks_at_receive.append(len(received))
        if loop.ticks == 20:
            publisher.publish(joint_state_msg(time_msg(1.0), *[np.zeros(7)] * 3))
        if len(received) and loop.ticks > 40:
            loop.stop_requested = True

    loop = FixedRateLoop(node, 200.0, tick, poll=[plain, with_info])
    deadline = time.monotonic() + 10
    while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    loop.run(executor)
    executor.remove_node(node)
    assert len(received) == 1 and len(infos) == 1 and "source_timestamp" in infos[0]


def test_every_topic_has_a_qos_class_of_the_one_table():
    for topic, (_, kind) in TOPICS.items():
        assert kind in QOS, topic
        assert profile(kind).depth == QOS[kind]["depth"]
    with pytest.raises(KeyError, match="unknown QoS class 'fast'"):
        profile("fast")
