"""What the view draws: Rerun entities on one timeline, ``ros_time`` (the messages' stamps).

Entities (the blueprint, ``blueprint.py``, lays them out):

- ``/leader/panda/...`` and ``/follower/panda/...``: each arm's URDF (example-robot-data's Panda, the
  one pinocchio and PyBullet load), its frames prefixed ``leader/`` and ``follower/``; a pose's seven
  joint transforms are logged together on ``/<arm>/joints`` (one entity, so a browser catching up
  never shows a pose half applied: the rows of one entity travel in the same chunks). By default each
  link is drawn with its collision mesh (``light_urdf``); ``meshes="visual"`` draws the detailed ones.
  Both arms stand in the same world frame
  (teleoperation maps the leader's pad to the follower's one to one), so the leader is drawn shifted
  by ``leader_offset_m`` to stand beside the follower instead of inside it.
- ``/world/phantom/cloud`` (the cloud of /phantom/points) and ``/world/phantom/inclusions``;
- ``/world/forces/contact`` (the phantom's force on the follower's pad) and ``/world/forces/feedback``
  (the wall's force on the leader's pad), arrows of ``ARROW_M_PER_N`` from each pad;
- ``/taxels``: the 4 × 6 normal forces as a colour image (viridis, 0 to ``taxel_full_scale_n``);
- ``/plots/forces/{contact,feedback}`` (N), ``/plots/tracking/error_mm``, ``/plots/latency/{p50,p99}``.
"""
from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import numpy as np
import rerun as rr

from palpation_ros.robots.panda_model import ARM_JOINTS, FINGER_JOINTS, urdf_package_root

TIMELINE = "ros_time"
ARMS = ("leader", "follower")
ARROW_M_PER_N = 0.05  # an arrow 5 cm long per newton: a contact's few N reach past the hand
CLOUD_COLOUR = (235, 184, 158)  # the phantom's silicone, as PyBullet draws it (phantom.PHANTOM_COLOUR_RGBA)
INCLUSION_COLOUR = (140, 26, 26)
FOUND_COLOUR = (230, 40, 40)   # the map's estimate, beside the definition's inclusion
CONTACT_COLOUR = (230, 60, 40)
FEEDBACK_COLOUR = (40, 120, 230)
MESHES = ("collision", "visual")


def light_urdf(urdf: Path) -> str:
    """The URDF's text with each link's visual mesh replaced by its collision mesh where it has one.

    Why: example-robot-data's visual meshes are 11 MB of COLLADA an arm (134 924 triangles), its
    collision meshes 136 kB of STL (2364). A browser without a GPU draws every frame in software
    (SwiftShader); the recording's static part shrinks from 13.9 to 0.7 MB (docs/performance.md)."""
    collision_dir = urdf.parent.parent / "meshes" / "collision"

    def lighter(match: re.Match) -> str:
        stem = match.group(2)
        return f"{match.group(1)}collision/{stem}.stl" if (collision_dir / f"{stem}.stl").is_file() else match.group(0)

    return re.sub(r"(/meshes/)visual/([\w-]+)\.dae", lighter, urdf.read_text())


class Scene:
    """One Rerun recording of the graph; every ``log_*`` call takes the time it shows (ROS seconds)."""

    def __init__(self, recording: rr.RecordingStream, urdf: Path, leader_offset_m=(0.0, -0.8, 0.0),
                 finger_opening_m: float = 0.0, taxel_full_scale_n: float = 1.0, meshes: str = "collision"):
        if meshes not in MESHES:
            raise ValueError(f"meshes must be one of {', '.join(MESHES)} (got {meshes!r})")
        self.rec = recording
        self.offsets = {"leader": np.asarray(leader_offset_m, float), "follower": np.zeros(3)}
        self.taxel_full_scale_n = taxel_full_scale_n
        recording.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        # Rerun's URDF importer resolves package://example-robot-data/... through ROS_PACKAGE_PATH.
        package_root = str(urdf_package_root(urdf))
        if package_root not in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
            os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join(
                p for p in (package_root, os.environ.get("ROS_PACKAGE_PATH")) if p)
        self.joints = {}
        with tempfile.TemporaryDirectory(prefix="palpation-view-") as scratch:
            drawn = urdf
            if meshes == "collision":
                drawn = Path(scratch) / urdf.name
                drawn.write_text(light_urdf(urdf))
            trees = {}
            for arm in ARMS:
                trees[arm] = rr.urdf.UrdfTree.from_file_path(drawn, arm, frame_prefix=f"{arm}/",
                                                             static_transform_entity_path=f"/{arm}/tf_static")
                trees[arm].log_urdf_to_recording(recording)
        for arm, tree in trees.items():
            recording.log(f"/{arm}/base", rr.Transform3D(translation=self.offsets[arm], parent_frame="tf#/",
                                                         child_frame=f"{arm}/{tree.root_link().name}"), static=True)
            self.joints[arm] = [tree.get_joint_by_name(name) for name in ARM_JOINTS]
            # The fingers are locked (as in the arm model); the URDF's static transforms hold them closed.
            if finger_opening_m:
                self.joints[arm] += [tree.get_joint_by_name(name) for name in FINGER_JOINTS]
        self.finger_opening_m = finger_opening_m

    def at(self, stamp_s: float) -> None:
        self.rec.set_time(TIMELINE, timestamp=stamp_s)

    def log_arm(self, arm: str, stamp_s: float, q: np.ndarray) -> None:
        """Pose one arm by its seven joint positions (rad)."""
        self.at(stamp_s)
        values = list(q) + [self.finger_opening_m] * (len(self.joints[arm]) - len(q))
        for joint, value in zip(self.joints[arm], values):
            self.rec.log(f"/{arm}/joints", joint.compute_transform(float(value), clamp=False))

    def log_phantom(self, points: np.ndarray, inclusion_centres_m: np.ndarray, inclusion_diameters_m: np.ndarray) -> None:
        """The phantom's cloud (N, 3) and its inclusions (world, m), for the whole run."""
        self.rec.log("/world/phantom/cloud", rr.Points3D(points, colors=CLOUD_COLOUR, radii=0.001), static=True)
        if len(inclusion_centres_m):
            radii = np.repeat(np.asarray(inclusion_diameters_m, float)[:, None] / 2, 3, axis=1)
            self.rec.log("/world/phantom/inclusions",
                         rr.Ellipsoids3D(centers=inclusion_centres_m, half_sizes=radii, colors=INCLUSION_COLOUR,
                                         fill_mode="solid"), static=True)

    def log_force(self, kind: str, stamp_s: float, arm: str, pad_m: np.ndarray, force_n: np.ndarray) -> None:
        """``kind`` 'contact' or 'feedback': an arrow of the force (N, world axes) from the arm's pad
        (m, the arm's world) and its magnitude in the force plot."""
        self.at(stamp_s)
        self.rec.log(f"/world/forces/{kind}",
                     rr.Arrows3D(origins=[pad_m + self.offsets[arm]], vectors=[ARROW_M_PER_N * force_n],
                                 colors=CONTACT_COLOUR if kind == "contact" else FEEDBACK_COLOUR, radii=0.005))
        self.rec.log(f"/plots/forces/{kind}", rr.Scalars(float(np.linalg.norm(force_n))))

    def log_taxels(self, stamp_s: float, normal_n: np.ndarray) -> None:
        """The rows × cols normal forces (N) as a viridis image, 0 to ``taxel_full_scale_n``."""
        from matplotlib import colormaps

        self.at(stamp_s)
        rgb = colormaps["viridis"](np.clip(normal_n / self.taxel_full_scale_n, 0.0, 1.0))[..., :3]
        self.rec.log("/taxels", rr.Image((255 * rgb).astype(np.uint8), color_model="RGB"))

    def log_scalar(self, path: str, stamp_s: float, value: float) -> None:
        self.at(stamp_s)
        self.rec.log(f"/plots/{path}", rr.Scalars(float(value)))

    def log_map(self, stamp_s: float, cells_m: np.ndarray, probability: np.ndarray, cell_m: float) -> None:
        """The stiffness map's cells (N, 3, world) coloured by P(inclusion): blue 0 to red 1 (coolwarm)."""
        from matplotlib import colormaps

        self.at(stamp_s)
        rgb = colormaps["coolwarm"](np.clip(probability, 0.0, 1.0))[:, :3]
        self.rec.log("/world/phantom/stiffness_map", rr.Points3D(cells_m, colors=(255 * rgb).astype(np.uint8),
                                                                 radii=cell_m / 2))

    def log_found(self, stamp_s: float, centres_m: np.ndarray, diameters_m: np.ndarray, labels: list[str]) -> None:
        """The inclusions the map found (world), sized by their estimated diameters, labelled."""
        self.at(stamp_s)
        radii = np.repeat(np.asarray(diameters_m, float)[:, None] / 2, 3, axis=1)
        self.rec.log("/world/phantom/found", rr.Ellipsoids3D(centers=centres_m, half_sizes=radii, colors=FOUND_COLOUR,
                                                             labels=labels or None, fill_mode=rr.components.FillMode.MajorWireframe))
