"""The follower's wrist RGB-D camera: a PyBullet depth render turned into the phantom's point cloud.

The picture is taken once, before teleoperation, with the arm lifted so that the camera (mounted on
the hand, ``mount_offset_m`` from the pad in pad axes, looking along the pad's z axis) is
``scan_height_m`` above the phantom's centre and sees all of it. The depth buffer is
back-projected to points, the robot's own pixels are dropped (self-filtering, as a real pipeline does
from the robot model), the table is removed by open3d's RANSAC plane segmentation, and the rest is
voxel-downsampled with normals estimated and oriented towards the camera.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.config import check_positive, from_params, param


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    width_px: int = param(320, "depth image width (px)")
    height_px: int = param(240, "depth image height (px)")
    # RealSense D435 depth field of view (87° × 58°).
    vertical_fov_deg: float = param(58.0, "vertical field of view (°)")
    near_m: float = param(0.05, "nearest depth the camera sees (m)")
    far_m: float = param(1.5, "farthest depth the camera sees (m)")
    scan_height_m: float = param(0.35, "wrist camera height above the phantom for the one capture (m)")
    # Beside the hand.
    mount_offset_m: tuple = param((0.06, 0.0, -0.10), "camera position from the pad origin, pad axes (m)")
    voxel_m: float = param(0.002, "voxel size of the published cloud (m)")

    def __post_init__(self):
        check_positive("CameraConfig", width_px=self.width_px, height_px=self.height_px,
                       vertical_fov_deg=self.vertical_fov_deg, near_m=self.near_m, far_m=self.far_m,
                       scan_height_m=self.scan_height_m, voxel_m=self.voxel_m)

    @classmethod
    def from_params(cls, params: dict) -> "CameraConfig":
        return from_params(cls, params, "camera parameters")


def capture_cloud(client: int, eye_m: np.ndarray, target_m: np.ndarray, config: CameraConfig,
                  ignore_bodies: tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Render depth from ``eye_m`` looking at ``target_m`` (world) and return the object cloud.

    Returns (N, 3) points and unit normals in world coordinates; pixels of ``ignore_bodies`` (the
    robot) are dropped before the table plane is removed.
    """
    import open3d as o3d
    import pybullet as p

    w, h = config.width_px, config.height_px
    forward = np.asarray(target_m, float) - np.asarray(eye_m, float)
    up = np.array([1.0, 0.0, 0.0]) if abs(forward[2]) > 0.9 * np.linalg.norm(forward) else np.array([0.0, 0.0, 1.0])
    view = p.computeViewMatrix(list(eye_m), list(target_m), up.tolist(), physicsClientId=client)
    projection = p.computeProjectionMatrixFOV(config.vertical_fov_deg, w / h, config.near_m, config.far_m,
                                              physicsClientId=client)
    _, _, _, depth, segmentation = p.getCameraImage(w, h, view, projection, renderer=p.ER_TINY_RENDERER,
                                                    physicsClientId=client)
    depth = np.reshape(depth, (h, w))
    segmentation = np.reshape(segmentation, (h, w))
    keep = (depth < 0.9999) & ~np.isin(segmentation & ((1 << 24) - 1), ignore_bodies)
    # Back-project through the inverse of projection·view (OpenGL, column-major matrices). TinyRenderer
    # samples pixel (u, v) at its corner (u, v + 1) in image coordinates, not at its centre: with the
    # centre the cloud sat half a pixel (~0.5 mm here) off the body along both image axes (measured on
    # a block's edges), enough for the examiner's surveyed rim to put the pad's edge over air.
    clip_to_world = np.linalg.inv(np.reshape(projection, (4, 4)).T @ np.reshape(view, (4, 4)).T)
    v, u = np.nonzero(keep)
    ndc = np.stack([2.0 * u / w - 1.0, 1.0 - 2.0 * (v + 1.0) / h, 2.0 * depth[v, u] - 1.0,
                    np.ones(len(u))])
    world = clip_to_world @ ndc
    points = (world[:3] / world[3]).T
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud = cloud.voxel_down_sample(config.voxel_m)
    _, table = cloud.segment_plane(distance_threshold=0.0015, ransac_n=3, num_iterations=200,
                                   probability=0.9999)
    plane_z = np.median(np.asarray(cloud.points)[table, 2])
    above = np.flatnonzero(np.asarray(cloud.points)[:, 2] > plane_z + 0.002)
    if len(above) < 100:
        raise ValueError(f"the wrist camera sees no object above the table ({len(above)} points)")
    cloud = cloud.select_by_index(above)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * config.voxel_m, max_nn=30))
    cloud.orient_normals_towards_camera_location(np.asarray(eye_m, float))
    return np.asarray(cloud.points).copy(), np.asarray(cloud.normals).copy()
