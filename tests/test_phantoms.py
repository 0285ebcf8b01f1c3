"""Phantom definitions, their stiffness fields and clouds, the soft contact and the tactile skin."""
import re
import subprocess
import sys

import numpy as np
import pybullet as p
import pytest
import yaml

from palpation_ros.config import FileFormatError, config_dir
from palpation_ros.phantoms import contact
from palpation_ros.phantoms.contact import Pad, contact_patch
from palpation_ros.phantoms.phantom import Phantom, UnknownPhantomError, available_phantoms
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin

DOWN = np.diag([1.0, -1.0, -1.0])  # the pad pointing straight down
STILL = np.zeros(3)


def test_the_four_phantoms_of_the_design_are_defined():
    assert {"silicone_block", "training_phantom_1", "training_phantom_2", "breast_dome"} <= set(available_phantoms())
    block = Phantom.load("silicone_block")
    np.testing.assert_allclose(block.size_m, [0.15, 0.15])
    assert block.top_z_m == pytest.approx(0.02)
    assert [l.thickness_m for l in block.layers] == [0.01, 0.01]
    assert len(block.inclusions) == 2
    one = Phantom.load("training_phantom_1")
    # seed 002's depths are the silicone over each inclusion (12 mm, 5 mm); depth_m is the centre's
    assert {(i.diameter_m, round(i.depth_m - i.diameter_m / 2, 6)) for i in one.inclusions} == {(0.010, 0.012)}
    assert sum(not s.has_inclusion for s in one.sites) == 4
    two = Phantom.load("training_phantom_2")
    assert {(i.diameter_m, round(i.depth_m - i.diameter_m / 2, 6)) for i in two.inclusions} == {(0.005, 0.005),
                                                                                    (0.008, 0.005)}
    dome = Phantom.load("breast_dome")
    assert dome.height.max() - dome.height.min() > 0.02  # curved


def test_unknown_phantom_names_the_choices():
    with pytest.raises(UnknownPhantomError, match="unknown phantom 'liver'.*silicone_block"):
        Phantom.load("liver")


def test_malformed_phantom_files_are_named(tmp_path):
    definition = yaml.safe_load((config_dir() / "phantoms" / "training_phantom_1.yaml").read_text())
    broken = dict(definition)
    del broken["layers"]
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(broken))
    with pytest.raises(ValueError, match="missing 'layers'"):
        Phantom.load(path)
    deep = dict(definition, inclusions=[{"label": "x", "center_xy_m": [0, 0], "depth_m": 0.039, "diameter_m": 0.01}])
    path.write_text(yaml.safe_dump(deep))
    with pytest.raises(ValueError, match="does not fit inside the silicone"):
        Phantom.load(path)
    outside = dict(definition, free_sites=[{"label": "none", "center_xy_m": [0.3, 0]}])
    path.write_text(yaml.safe_dump(outside))
    with pytest.raises(ValueError, match="outside the"):
        Phantom.load(path)
    for wrong, message in ((dict(definition, layers=[{"thickness_m": 0.01}]), "missing 'layers\\[0\\].youngs_modulus_pa'"),
                           (dict(definition, pose={"position_m": [0.5, "left", 0]}), "'pose.position_m' must be 3"),
                           (dict(definition, inclusions=[[0, 0]]), "'inclusions\\[0\\]' must be a mapping")):
        path.write_text(yaml.safe_dump(wrong))
        with pytest.raises(ValueError, match=f"phantom file {re.escape(str(path))}: {message}"):
            Phantom.load(path)
    path.write_text("pose:\n  position_m: [0.5, 0, 0]\n  yaw_rad: \x07\n")  # a control character, line 3
    with pytest.raises(FileFormatError, match=f"{re.escape(str(path))}:3:12: cannot parse YAML: unacceptable character #x0007"):
        Phantom.load(path)


@pytest.mark.parametrize("name", ["silicone_block", "breast_dome"])
def test_surface_cloud_lies_on_the_surface_with_outward_normals(name):
    phantom = Phantom.load(name)
    points, normals = phantom.surface_cloud()
    heights = phantom.surface_height_world(points[:, :2])
    assert np.abs(points[:, 2] - heights).max() < 2e-4
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    assert normals[:, 2].min() > 0.5
    np.testing.assert_allclose(normals, phantom.surface_normal_world(points[:, :2]), atol=0.05)


@pytest.mark.parametrize("name", ["training_phantom_1", "training_phantom_2", "breast_dome"])
def test_stiffness_is_higher_over_inclusions(name):
    phantom = Phantom.load(name)
    grid = np.array(np.meshgrid(phantom.grid_x, phantom.grid_y, indexing="ij"))
    for site in phantom.sites:
        cell = np.unravel_index(np.argmin(((grid.T - site.xy_m) ** 2).sum(axis=-1).T), phantom.stiffness.shape)
        base = 1.0 / phantom._column_compliance(phantom.height[cell])
        assert (phantom.stiffness[cell] > 1.5 * base) == site.has_inclusion, site


def test_phantom_body_appears_in_pybullet():
    client = p.connect(p.DIRECT)
    try:
        phantom = Phantom.load("breast_dome")
        body = phantom.add_to_pybullet(client)
        assert p.getNumBodies(physicsClientId=client) == 1 + len(phantom.inclusions)
        position, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
        np.testing.assert_allclose(position, phantom.position_m)
    finally:
        p.disconnect(client)


def press(phantom, xy_phantom, depth_m, rotation=DOWN, velocity=STILL):
    top = phantom.to_world(np.array([[*xy_phantom, phantom.sample_fields(np.array([xy_phantom]))[0, 0]]]))[0]
    return contact_patch(phantom, Pad(), top - [0.0, 0.0, depth_m], rotation, velocity, STILL)


def test_soft_contact_indents_millimetres_under_a_few_newtons():
    phantom = Phantom.load("silicone_block")
    assert press(phantom, (0.0, -0.05), -0.001).force_n[2] == 0.0  # 1 mm above: no contact
    forces = [press(phantom, (0.0, -0.05), d).force_n[2] for d in (0.001, 0.002, 0.004)]
    assert 0.5 < forces[0] < forces[1] < forces[2] < 10.0
    assert forces[2] > 2 * forces[1] * 0.9  # roughly linear at small strain, then stiffening


def test_the_contact_kernel_is_compiled_before_the_first_touch():
    """Compiled at import, once for every memory layout: a first touch that compiled stalled the follower's
    500 Hz loop for 0.3-2.4 s. Whatever arrays a caller hands in (a transposed rotation, a strided
    position), no second version is compiled at a call."""
    code = ("from palpation_ros.phantoms.contact import _patch_kernel as k; "
            "print(len(k.signatures), len(k.overloads))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split() \
        == ["1", "1"]
    phantom = Phantom.load("silicone_block")
    top = phantom.to_world(np.array([[0.0, -0.05, phantom.sample_fields(np.array([[0.0, -0.05]]))[0, 0]]]))[0]
    twist = np.zeros(12)
    position = np.repeat(top - [0.0, 0.0, 0.002], 2)[::2]  # a strided view
    patch = contact_patch(phantom, Pad(), position, np.asfortranarray(DOWN), twist[::2], twist[::4])
    assert not position.flags.c_contiguous and patch.force_n[2] > 0.5
    assert len(contact._patch_kernel.overloads) == 1


def test_tactile_map_is_higher_over_a_10mm_inclusion_at_12mm_depth():
    phantom = Phantom.load("training_phantom_1")
    skin = TactileSkin(Pad(), TactileConfig(), seed=1)
    inclusion = next(s for s in phantom.sites if s.label == "10mm")
    free = next(s for s in phantom.sites if not s.has_inclusion)
    over = skin.read(press(phantom, inclusion.xy_m, 0.003))[:, :, 0]
    healthy = skin.read(press(phantom, free.xy_m, 0.003))[:, :, 0]
    # under 12 mm of silicone a 10 mm lump is a modest bump (seed 002 finds it hard to feel)
    assert over.max() > 1.2 * healthy.max()
    assert over.sum() > 1.1 * healthy.sum()
    # The peak sits on the taxels over the inclusion (the pad's centre), not at its edge.
    peak = np.unravel_index(over.argmax(), over.shape)
    assert 1 <= peak[0] <= 2 and 2 <= peak[1] <= 3


def test_shear_follows_the_sliding_direction_and_taxels_sum_to_the_pad_force():
    phantom = Phantom.load("silicone_block")
    skin = TactileSkin(Pad(), TactileConfig(normal_noise_n=0.0, shear_noise_n=0.0, gain_spread=0.0))
    site = (0.0, -0.05)
    for velocity, axis, sign in (((0.0, 0.01, 0.0), 2, +1), ((0.0, -0.01, 0.0), 2, -1), ((0.01, 0.0, 0.0), 1, -1)):
        patch = press(phantom, site, 0.003, velocity=np.array(velocity))
        readings = skin.read(patch)
        # Pad axes are (world x, −world y, −world z): friction opposes the motion in world axes.
        assert sign * readings[:, :, axis].sum() > 0.2
        np.testing.assert_allclose(TactileSkin.total_force(readings), patch.force_n @ DOWN, atol=1e-9)


def test_tilt_and_depth_change_the_map():
    phantom = Phantom.load("silicone_block")
    skin = TactileSkin(Pad(), TactileConfig(normal_noise_n=0.0, shear_noise_n=0.0))
    flat = skin.read(press(phantom, (0.0, -0.05), 0.003))[:, :, 0]
    deeper = skin.read(press(phantom, (0.0, -0.05), 0.005))[:, :, 0]
    assert deeper.sum() > 1.5 * flat.sum()
    c, s = np.cos(0.05), np.sin(0.05)
    tilted = DOWN @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # about the pad's x axis
    tilt = skin.read(press(phantom, (0.0, -0.05), 0.003, rotation=tilted))[:, :, 0]
    # One end of the pad presses harder than the other (a 2.9° tilt over 28 mm: ±0.7 mm of depth).
    ends = sorted([tilt[:, 0].sum(), tilt[:, -1].sum()])
    assert ends[1] > 1.3 * ends[0]
    assert abs(flat[:, 0].sum() - flat[:, -1].sum()) < 0.05 * flat[:, 0].sum()


def test_skin_noise_is_seeded():
    phantom = Phantom.load("silicone_block")
    patch = press(phantom, (0.0, 0.0), 0.002)
    a = TactileSkin(Pad(), seed=3).read(patch)
    b = TactileSkin(Pad(), seed=3).read(patch)
    c = TactileSkin(Pad(), seed=4).read(patch)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0
    assert a.shape == (4, 6, 3)
