"""The Panda as pinocchio and PyBullet see it, and the torque-controlled arm's safety."""
import numpy as np
import pybullet as p
import pytest

from palpation_ros.robots.arm_sim import ArmSim, UnsafeCommandError
from palpation_ros.robots.panda_model import TORQUE_LIMITS_NM, PandaConfig, PandaModel, find_panda_urdf


@pytest.fixture(scope="module")
def arm():
    sim = ArmSim(PandaModel())
    yield sim
    sim.close()


def random_configurations(model, n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lower_limits + 0.1, model.upper_limits - 0.1, size=(n, 7))


def pybullet_pad_pose(sim):
    """The pad frame from PyBullet's own forward kinematics: the parent link frame times the offset."""
    link = sim.link_index[sim.model.config.tool_parent_frame]
    state = p.getLinkState(sim.body, link, computeForwardKinematics=True, physicsClientId=sim.client)
    frame_pos, frame_quat = state[4], state[5]
    pos, _ = p.multiplyTransforms(frame_pos, frame_quat, sim.model.config.tool_offset_xyz_m, [0, 0, 0, 1])
    rot = np.array(p.getMatrixFromQuaternion(frame_quat)).reshape(3, 3)
    return np.array(pos), rot, link, state


def test_pinocchio_and_pybullet_agree_on_pad_pose_and_jacobian(arm):
    model = arm.model
    for q in random_configurations(model, 20):
        arm.reset(q)
        pos_bullet, rot_bullet, link, state = pybullet_pad_pose(arm)
        pos_pin, rot_pin = model.tool_pose(q)
        assert np.linalg.norm(pos_pin - pos_bullet) < 1e-4  # 0.1 mm
        assert np.abs(rot_pin - rot_bullet).max() < 1e-6
        # PyBullet's Jacobian point is given in the link's centre-of-mass frame.
        com_pos, com_quat = state[0], state[1]
        inv_pos, inv_quat = p.invertTransform(com_pos, com_quat)
        local, _ = p.multiplyTransforms(inv_pos, inv_quat, pos_bullet.tolist(), [0, 0, 0, 1])
        joints = q.tolist() + [model.config.finger_opening_m] * 2
        lin, ang = p.calculateJacobian(arm.body, link, local, joints, [0.0] * 9, [0.0] * 9,
                                       physicsClientId=arm.client)
        jac_bullet = np.vstack([np.array(lin)[:, :7], np.array(ang)[:, :7]])
        np.testing.assert_allclose(model.tool_jacobian(q), jac_bullet, atol=1e-6)


def test_gravity_compensation_holds_the_arm_still(arm):
    arm.reset(arm.model.ready_q)
    for _ in range(2000):
        arm.step(arm.observe(), np.zeros(7))
    q, dq = arm.state()
    assert np.abs(q - arm.model.ready_q).max() < 1e-6
    assert np.abs(dq).max() < 1e-5


def test_torque_is_clipped_to_franka_limits(arm):
    arm.reset(arm.model.ready_q)
    applied = arm.step(arm.observe(), np.full(7, 1e4))
    np.testing.assert_allclose(applied, TORQUE_LIMITS_NM)


def test_joint_limit_push_back_keeps_the_arm_in_range(arm):
    model = arm.model
    arm.reset(model.ready_q)
    push = np.zeros(7)
    push[0] = 20.0  # drive joint 1 toward its upper limit
    for _ in range(3000):
        arm.step(arm.observe(), push)
    q, _ = arm.state()
    assert q[0] <= model.upper_limits[0] + 1e-3


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_is_refused_and_never_reaches_the_simulator(arm, bad):
    arm.reset(arm.model.ready_q)
    before = arm.state()
    command = np.zeros(7)
    command[4] = bad
    with pytest.raises(UnsafeCommandError, match="panda_joint5"):
        arm.step(arm.observe(), command)
    after = arm.state()
    np.testing.assert_array_equal(before[0], after[0])  # nothing was stepped
    with pytest.raises(UnsafeCommandError, match="expected 7"):
        arm.step(arm.observe(), np.zeros(6))


def test_missing_robot_description_is_named(monkeypatch, tmp_path):
    missing = tmp_path / "no_panda.urdf"
    monkeypatch.setenv("PALPATION_PANDA_URDF", str(missing))
    with pytest.raises(FileNotFoundError, match="robot description not found.*no_panda.urdf"):
        find_panda_urdf()
    with pytest.raises(FileNotFoundError, match="robot description not found"):
        PandaModel(urdf=missing)


def test_bad_robot_parameters_are_named():
    with pytest.raises(ValueError, match="tool_offset_xyz_m needs 3 values"):
        PandaConfig(tool_offset_xyz_m=(0.0, 0.0))
    with pytest.raises(ValueError, match="finger_opening_m"):
        PandaConfig(finger_opening_m=0.5)
    with pytest.raises(ValueError, match="tool_parent_frame 'no_such_link'"):
        PandaModel(PandaConfig(tool_parent_frame="no_such_link"))


def test_inverse_kinematics_reaches_the_ready_pose_and_rejects_unreachable():
    model = PandaModel()
    target, rotation = model.tool_pose(model.ready_q)
    q = model.inverse_kinematics(target + [0.02, 0.03, -0.01], rotation, model.ready_q)
    np.testing.assert_allclose(model.tool_pose(q)[0], target + [0.02, 0.03, -0.01], atol=1e-4)
    with pytest.raises(ValueError, match="out of reach"):
        model.inverse_kinematics(np.array([2.0, 0.0, 0.5]), rotation, model.ready_q)


def test_a_second_data_shares_the_model_and_leaves_the_first_data_alone():
    model = PandaModel()
    other = model.with_own_data()
    assert other.model is model.model and other.data is not model.data
    bent = model.ready_q + 0.3
    model.tool_pose(model.ready_q)
    placement = model.data.oMf[model.tool_frame_id].translation.copy()
    np.testing.assert_allclose(other.tool_pose(bent)[0], PandaModel().tool_pose(bent)[0])
    np.testing.assert_array_equal(model.data.oMf[model.tool_frame_id].translation, placement)


def test_an_observer_stream_keeps_the_peak_of_its_window():
    """The contact wrench at 125 Hz from 500 Hz states: every fourth sample is published, and it is the
    strongest of its window with its own stamp, so a 2 ms spike between two published samples is in
    the stream; a rate that does not divide the state rate is refused."""
    from palpation_ros.sensors.peak_hold import PeakHold
    from palpation_ros.topics import observer_every

    every = observer_every(500.0, 125.0)
    assert every == 4
    hold = PeakHold(every)
    forces = [1.0, 1.0, 1.0, 1.0, 1.0, 14.0, 1.0, 1.0, 2.0, 3.0, 2.5, 0.0]
    published = []
    for stamp, force in enumerate(forces):
        if hold.offer(stamp, np.array([0.0, 0.0, force, 0.0, 0.0, 0.0])):
            published.append(hold.take())
    assert [(stamp, wrench[2]) for stamp, wrench in published] == [(0, 1.0), (5, 14.0), (9, 3.0)]
    assert max(w[2] for _, w in published) == max(forces) == hold.largest_n
    for rate in (0.0, 300.0, 1000.0):
        with pytest.raises(ValueError, match="observer_rate_hz"):
            observer_every(500.0, rate)
