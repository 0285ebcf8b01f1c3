"""The scene's URDF, its transform tree and the bag form of /tf, against pinocchio, mcap-ros2-support
and rosbags (the graph's bag is checked in tests/test_graph.py)."""
import numpy as np
import pinocchio as pin
import pytest
from mcap_ros2._dynamic import serialize_dynamic
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from palpation_ros.bags import BagWriter
from palpation_ros.bags.tf import TF_TYPE, TFEncoder, tf_definition
from palpation_ros.phantoms.contact import PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.description import robot_description
from palpation_ros.robots.panda_model import (ARM_JOINTS, FOLLOWER_JOINTS, LEADER_JOINTS, PandaConfig,
                                              PandaModel)
from palpation_ros.robots.transforms import SceneTransforms, Transform, TransformRecorder
from palpation_ros.ros.messages import joint_state_msg, read_joint_state, time_msg

PHANTOM = Phantom.load("silicone_block")


@pytest.fixture(scope="module")
def scene():
    return SceneTransforms(robot_description(PandaConfig(), PadConfig(), PHANTOM, (0.5, 0.0, 0.3)))


def world_poses(transforms, static=()) -> dict[str, pin.SE3]:
    """Compose parent → child transforms (parents first) into world poses of every child frame."""
    poses = {"world": pin.SE3.Identity()}
    for t in [*static, *transforms]:
        poses[t.child] = poses[t.parent] * pin.XYZQUATToSE3(np.r_[t.translation_m, t.rotation_xyzw])
    return poses


def test_the_description_holds_both_arms_the_pad_and_the_phantom(scene):
    model = scene.model
    assert model.nq == 14  # 7 + 7: the fingers are locked, so fixed
    assert {model.names[i] for i in range(1, model.njoints)} == set(LEADER_JOINTS) | set(FOLLOWER_JOINTS)
    for frame in ("world", "tactile_pad", "phantom", "heart_camera", "leader/panda_hand", "follower/panda_hand"):
        assert model.existFrame(frame), frame
    static = {t.child: t for t in scene.static_transforms()}
    assert set(static) == {"phantom", "heart_camera"}
    np.testing.assert_allclose(static["phantom"].translation_m, PHANTOM.position_m)


def test_an_arm_state_poses_every_link_of_that_arm_as_pinocchio_and_the_pad_model_do(scene):
    q = np.array(PandaConfig().ready_joint_positions_rad) + np.linspace(-0.3, 0.3, 7)
    transforms = scene.arm_transforms(FOLLOWER_JOINTS, q)
    children = {t.child for t in transforms}
    assert children == {f"follower/panda_link{i}" for i in range(9)} | {
        "follower/panda_hand", "follower/panda_hand_tcp", "follower/panda_leftfinger", "follower/panda_rightfinger",
        "tactile_pad"}
    position, rotation = PandaModel().tool_pose(q)
    pad = world_poses(transforms)["tactile_pad"]
    np.testing.assert_allclose(pad.translation, position, atol=1e-12)
    np.testing.assert_allclose(pad.rotation, rotation, atol=1e-12)
    leader = world_poses(scene.arm_transforms(LEADER_JOINTS, q))
    assert "tactile_pad" not in leader
    np.testing.assert_allclose(leader["leader/panda_link7"].translation,
                               world_poses(transforms)["follower/panda_link7"].translation, atol=1e-12)
    assert not scene.knows(ARM_JOINTS)  # an old bag's unprefixed names pose nothing
    with pytest.raises(ValueError, match="not moving joints of the robot description"):
        scene.arm_transforms(ARM_JOINTS, q)


def test_a_description_that_does_not_load_is_refused():
    with pytest.raises(ValueError, match="does not load as a URDF"):
        SceneTransforms("<robot name='x'><link name='a'/>")


def test_packed_tf_messages_are_the_bytes_of_the_generic_encoder():
    reference = serialize_dynamic(TF_TYPE, tf_definition())[TF_TYPE]
    rng = np.random.default_rng(1)
    names = ["world", "a", "leader/panda_link1", "tactile_pad", "bb", "ccc", "follower/panda_hand_tcp"]
    transforms = [Transform(names[i % 7], names[(3 * i + 1) % 7], rng.normal(size=3), rng.normal(size=4))
                  for i in range(14)]
    encode = TFEncoder()
    stamp_ns = 1_797_444_321_486_110_201
    for n in range(len(transforms) + 1):  # every count, so every padding the names give
        expected = reference({"transforms": [
            {"header": {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": t.parent},
             "child_frame_id": t.child,
             "transform": {"translation": dict(zip("xyz", t.translation_m.tolist())),
                           "rotation": dict(zip("xyzw", t.rotation_xyzw.tolist()))}} for t in transforms[:n]]})
        assert encode(stamp_ns, transforms[:n]) == bytes(expected), n


def test_the_recorder_side_writes_tf_that_rosbags_reads(tmp_path):
    """TransformRecorder, fed 1 s of 500 Hz serialized follower states, writes /tf_static once and /tf at
    125 Hz; rosbags decodes both, stamps and all."""
    from rclpy.serialization import serialize_message

    description = robot_description(PandaConfig(), PadConfig(), PHANTOM)
    q = np.array(PandaConfig().ready_joint_positions_rad)
    t0_ns = 1_797_000_000_000_000_000
    with BagWriter(tmp_path / "bag") as bag:
        bag.add_topic("/follower/joint_states", "sensor_msgs/msg/JointState")
        recorder = TransformRecorder(bag, 125.0)
        recorder.set_description(description, t0_ns)
        for k in range(500):
            stamp_ns = t0_ns + k * 2_000_000
            msg = joint_state_msg(time_msg(stamp_ns * 1e-9), q + 1e-3 * k, np.zeros(7), np.zeros(7), FOLLOWER_JOINTS)
            data = serialize_message(msg)
            bag.write("/follower/joint_states", data, stamp_ns)
            if recorder.due("/follower/joint_states", data):
                assert recorder.write(msg.name, msg.position, stamp_ns, stamp_ns)
    assert recorder.written == pytest.approx(125, abs=1)
    with AnyReader([tmp_path / "bag"]) as reader:
        by_topic = {}
        for connection, _, raw in reader.messages():
            by_topic.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    assert [t.child_frame_id for t in by_topic["/tf_static"][0].transforms] == ["phantom", "heart_camera"]
    last = by_topic["/tf"][-1].transforms
    assert len(last) == 14 and {t.header.frame_id for t in last} >= {"world", "follower/panda_leftfinger"}
    stamp = last[0].header.stamp
    assert (stamp.sec * 10**9 + stamp.nanosec - t0_ns) % 2_000_000 == 0  # a joint state's own stamp


def test_joint_states_carry_the_arm_prefix_and_read_with_or_without_it():
    q = np.linspace(0.1, 0.7, 7)
    for names in (LEADER_JOINTS, FOLLOWER_JOINTS):
        msg = joint_state_msg(time_msg(1.0), q, -q, np.zeros(7), names)
        assert msg.name[0] == names[0] and "/" in msg.name[0]
        np.testing.assert_allclose(read_joint_state(msg)[0], q)
    old = JointState(name=list(reversed(ARM_JOINTS)), position=list(q[::-1]), velocity=list(q[::-1]))
    np.testing.assert_allclose(read_joint_state(old)[0], q)


def test_the_foxglove_layout_shows_only_topics_the_graph_records():
    """config/foxglove_teleop.json: every panel of its layout is configured, and every topic it shows
    (3D topics and URDF layer, the image, plot paths, user-script inputs) is one the teleop graph
    records or one of the layout's own scripts outputs."""
    import json
    import re

    from palpation_ros.config import config_dir
    from palpation_ros.graph import SCENARIOS

    layout = json.loads((config_dir() / "foxglove_teleop.json").read_text())
    scripts = {re.search(r'export const output = "([^"]+)"', n["sourceCode"]).group(1): n["sourceCode"]
               for n in layout["userNodes"].values()}
    recorded = set(SCENARIOS["teleop"].expected_topics) | {"/diagnostics", "/tf", "/tf_static"}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])
    shown = set(layout["configById"]["3D!scene"]["topics"])
    shown |= {layer["topic"] for layer in layout["configById"]["3D!scene"]["layers"].values() if "topic" in layer}
    shown.add(layout["configById"]["Image!taxels"]["imageMode"]["imageTopic"])
    for panel, config in layout["configById"].items():
        if panel.startswith("Plot!"):
            shown |= {p["value"].split(".")[0] for p in config["paths"]}
    for source in scripts.values():
        inputs = re.search(r"export const inputs = \[([^\]]*)\]", source).group(1)
        shown |= set(re.findall(r'"([^"]+)"', inputs))
    assert {"/robot_description", "/phantom/points", "/tactile/image"} <= shown
    assert shown <= recorded | set(scripts), sorted(shown - recorded - set(scripts))
