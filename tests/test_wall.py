"""Seed 000's force-feedback wall (Eq. 3-4) and the rotation helpers it uses."""
import math

import numpy as np
import pinocchio as pin
import pytest

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.wall import VirtualWall, WallConfig, wall_normal_force, wall_torque
from palpation_ros.geometry import approach_frame, rpy_from_matrix, surface_frame, wrap_angle

CFG = WallConfig()
K1, K2, DZ = CFG.k1_n_per_m, CFG.k2_n, CFG.delta_z_m
SURFACE_Z = 0.02
DOWN = np.diag([1.0, -1.0, -1.0])  # pad pointing straight down


def force(z, z_ref=SURFACE_Z):
    return wall_normal_force(z, z_ref, K1, K2, DZ)


def rot_x(a):
    return pin.rpy.rpyToMatrix(a, 0.0, 0.0)


def rot_y(a):
    return pin.rpy.rpyToMatrix(0.0, a, 0.0)


@pytest.fixture(scope="module")
def flat_wall():
    """15 × 15 cm grid at z = 2 cm, 2.5 mm pitch, normals +z, centred on the origin."""
    xs = np.arange(-0.075, 0.0751, 0.0025)
    gx, gy = np.meshgrid(xs, xs)
    points = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, SURFACE_Z)])
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    return VirtualWall(points, normals)


# --- rotation helpers ---------------------------------------------------------------------------

def test_approach_frame_of_flat_surface_points_down():
    np.testing.assert_allclose(approach_frame([0, 0, 1]), DOWN, atol=1e-15)
    np.testing.assert_allclose(surface_frame([0, 0, 2.0]), np.eye(3), atol=1e-15)


def test_surface_and_approach_frames_of_a_tilted_normal():
    normal = np.array([0.3, -0.2, 0.9])
    unit = normal / np.linalg.norm(normal)
    for frame, z_axis in ((surface_frame(normal), unit), (approach_frame(normal), -unit)):
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(frame), 1.0)
        np.testing.assert_allclose(frame[:, 2], z_axis, atol=1e-12)
        # x is world x projected on the tangent plane: in the plane of world x and the normal.
        assert frame[:, 0] @ np.cross([1.0, 0, 0], unit) == pytest.approx(0.0, abs=1e-12)
        assert frame[0, 0] > 0
    np.testing.assert_allclose(approach_frame(normal)[:, 0], surface_frame(normal)[:, 0])


def test_surface_frame_falls_back_when_hint_is_parallel():
    frame = surface_frame([1.0, 0, 0], x_hint=(2.0, 0, 0))
    np.testing.assert_allclose(frame[:, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(frame[:, 2], [1, 0, 0], atol=1e-12)


def test_frame_helpers_validate_inputs():
    with pytest.raises(ValueError, match="normal has zero length"):
        surface_frame([0, 0, 0])
    with pytest.raises(ValueError, match="normal contains NaN/Inf"):
        approach_frame([0, np.nan, 1])
    with pytest.raises(ValueError, match="not a rotation matrix"):
        rpy_from_matrix(2 * np.eye(3))


def test_wrap_angle_and_rpy_round_trip():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    np.testing.assert_allclose(wrap_angle([0.1, -7.0]), [0.1, -7.0 + 2 * math.pi])
    rpy = np.array([0.3, -0.4, 2.5])
    R = pin.rpy.rpyToMatrix(*rpy)
    # The convention is R = Rz(yaw)·Ry(pitch)·Rx(roll).
    rz = pin.rpy.rpyToMatrix(0, 0, rpy[2])
    np.testing.assert_allclose(R, rz @ rot_y(rpy[1]) @ rot_x(rpy[0]), atol=1e-12)
    np.testing.assert_allclose(rpy_from_matrix(R), rpy, atol=1e-12)


# --- Eq. 4 -----------------------------------------------------------------------------------------

def test_normal_force_in_the_three_regions():
    assert force(SURFACE_Z + 0.001) == 0.0
    assert force(SURFACE_Z - 0.002) == pytest.approx(K1 * 0.002)
    assert force(SURFACE_Z - DZ - 0.003) == pytest.approx(K1 * DZ + K2 * (math.exp(0.003) - 1))


def test_normal_force_is_continuous_at_the_breakpoints():
    eps = 1e-9
    assert force(SURFACE_Z) == 0.0
    assert force(SURFACE_Z - eps) == pytest.approx(0.0, abs=1e-6)
    lower = SURFACE_Z - DZ
    assert force(lower) == pytest.approx(K1 * DZ)
    assert force(lower + eps) == pytest.approx(K1 * DZ, abs=1e-5)
    assert force(lower - eps) == pytest.approx(K1 * DZ, abs=1e-5)


def test_normal_force_never_decreases_with_depth():
    forces = [force(z) for z in np.linspace(SURFACE_Z + 0.01, SURFACE_Z - 0.03, 2001)]
    assert np.all(np.diff(forces) >= 0)
    assert forces[-1] > forces[len(forces) // 2] > 0


def test_normal_force_rejects_nan():
    with pytest.raises(ValueError, match="must be finite"):
        force(float("nan"))


# --- orientation law -------------------------------------------------------------------------------

def test_torque_zero_at_reference_and_restoring_for_small_tilts():
    gains = np.array(CFG.rotation_gains_nm_per_rad)
    np.testing.assert_allclose(wall_torque(DOWN, DOWN, gains, 0.5), 0.0, atol=1e-12)
    for axis, tilt in ((0, rot_x), (1, rot_y)):
        for angle in (0.1, -0.1):
            pad = tilt(angle) @ DOWN  # tilted about a world axis
            torque = wall_torque(pad, DOWN, gains, 0.5)
            assert np.sign(torque[axis]) == -np.sign(angle)
            assert torque[axis] == pytest.approx(-gains[axis] * angle)
            # It turns the pad back: positive along the rotation vector from pad to reference.
            assert torque @ pin.log3(DOWN @ pad.T) > 0


def test_orientation_errors_above_max_are_ignored():
    gains = np.array(CFG.rotation_gains_nm_per_rad)
    pad = rot_y(0.1) @ rot_x(math.radians(35)) @ DOWN
    torque = wall_torque(pad, DOWN, gains, CFG.max_orientation_error_rad)
    assert torque[0] == 0.0  # 35° about x: ignored
    assert torque[1] == pytest.approx(-gains[1] * 0.1)  # the small pitch error still acts


# --- the wall over a cloud -------------------------------------------------------------------------

def test_flat_wall_force_by_height(flat_wall):
    far = flat_wall.wrench([0.0, 0.0, SURFACE_Z + 0.03], DOWN)
    assert not far.active and far.z_ref is None
    assert far.distance_m == pytest.approx(0.03)
    np.testing.assert_array_equal(far.wrench, np.zeros(6))

    above = flat_wall.wrench([0.01, 0.01, SURFACE_Z + 0.015], DOWN)
    assert above.active and above.z_ref == pytest.approx(SURFACE_Z)
    np.testing.assert_allclose(above.wrench, 0.0, atol=1e-12)

    below = flat_wall.wrench([0.01, 0.01, SURFACE_Z - 0.001], DOWN)
    assert below.active and below.wrench[2] == pytest.approx(K1 * 0.001)
    np.testing.assert_array_equal(below.wrench[:2], [0.0, 0.0])


def test_ten_newton_push_stops_within_delta_z_plus_3mm(flat_wall):
    feedback = flat_wall.wrench([0.0, 0.0, SURFACE_Z - DZ - 0.003], DOWN)
    assert feedback.active and feedback.wrench[2] > 10.0


def test_flat_wall_torques(flat_wall):
    level = flat_wall.wrench([0.0, 0.0, SURFACE_Z + 0.005], DOWN)
    np.testing.assert_allclose(level.wrench[3:], 0.0, atol=1e-12)
    tilted = flat_wall.wrench([0.0, 0.0, SURFACE_Z + 0.005], rot_x(0.1) @ DOWN)
    assert tilted.wrench[3] == pytest.approx(-CFG.rotation_gains_nm_per_rad[0] * 0.1)
    tilted = flat_wall.wrench([0.0, 0.0, SURFACE_Z + 0.005], rot_y(-0.1) @ DOWN)
    assert tilted.wrench[4] == pytest.approx(CFG.rotation_gains_nm_per_rad[1] * 0.1)


def test_zref_cache_on_a_sloped_cloud():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.075, 0.075, size=(6000, 2))
    points = np.column_stack([xy, SURFACE_Z + 0.2 * xy[:, 0]])  # 20 % slope along x
    normal = np.array([-0.2, 0.0, 1.0]) / math.hypot(0.2, 1.0)
    wall = VirtualWall(points, np.tile(normal, (len(points), 1)))

    def brute_zref(p):
        nearest = np.argsort(np.linalg.norm(points - p, axis=1))[:CFG.neighbours]
        return points[nearest, 2].mean()

    start = np.array([0.0, 0.0, SURFACE_Z + 0.005])
    z0 = wall.wrench(start, DOWN).z_ref
    assert z0 == pytest.approx(brute_zref(start), abs=1e-12)
    step = np.array([0.0004, 0.0, 0.0])
    # Within zref_refresh_m (1 mm) of where it was computed, z_ref is kept ...
    assert wall.wrench(start + step, DOWN).z_ref == z0
    assert wall.wrench(start + 2 * step, DOWN).z_ref == z0
    # ... and refreshed once the pad is farther than that from that point (not from the last call).
    moved = start + 3 * step
    z1 = wall.wrench(moved, DOWN).z_ref
    assert z1 != z0 and z1 == pytest.approx(brute_zref(moved), abs=1e-12)
    assert z1 > z0  # the surface rises along +x


def test_wrench_rejects_nan_and_bad_shapes(flat_wall):
    with pytest.raises(ValueError, match="position contains NaN/Inf"):
        flat_wall.wrench([0.0, np.nan, 0.02], DOWN)
    with pytest.raises(ValueError, match="rotation contains NaN/Inf"):
        flat_wall.wrench([0.0, 0.0, 0.02], np.full((3, 3), np.inf))
    with pytest.raises(ValueError, match="position must have shape"):
        flat_wall.wrench([0.0, 0.0], DOWN)


def test_cloud_validation_and_small_cloud():
    pts = np.array([[0.0, 0.0, 0.02], [0.01, 0.0, 0.03]])
    up = np.tile([0.0, 0.0, 1.0], (2, 1))
    with pytest.raises(ValueError, match="empty"):
        VirtualWall(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="normals .* must match points"):
        VirtualWall(pts, up[:1])
    with pytest.raises(ValueError, match="points must have shape"):
        VirtualWall(pts[:, :2], up[:, :2])
    with pytest.raises(ValueError, match="NaN/Inf"):
        VirtualWall(np.where(pts == 0.03, np.nan, pts), up)
    with pytest.raises(ValueError, match="1 normals have zero length"):
        VirtualWall(pts, np.array([[0.0, 0, 1], [0, 0, 0]]))
    # Fewer points than `neighbours`: z_ref is the mean of all of them.
    assert VirtualWall(pts, up).wrench([0.0, 0.0, 0.025], DOWN).z_ref == pytest.approx(0.025)


def test_wall_config_from_params_and_validation():
    assert WallConfig.from_params(node_params(read_params_file(), "wall_model")) == WallConfig()
    with pytest.raises(ValueError, match="k2_n must be finite and > 0"):
        WallConfig(k2_n=-1.0)
    with pytest.raises(ValueError, match="rotation_gains_nm_per_rad needs 3 values"):
        WallConfig(rotation_gains_nm_per_rad=(1.0, 1.0))
    with pytest.raises(ValueError, match="neighbours must be an integer"):
        WallConfig(neighbours=10.5)
    with pytest.raises(ValueError, match="wall_model parameters: .*delta_z_m"):
        WallConfig.from_params({"delta_z_m": 0})
