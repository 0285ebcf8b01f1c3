"""The surface-relative palpation path: where over the top surface the pad is, and how deep, on any phantom.

A path learned on one phantom carries to another in these coordinates (u, v, d):

- u, v: the pad centre's position over the top surface (``Phantom.top_half_extent_m``: a block's
  face, a dome's cap), normalised to the range the pad centre can take there, so that ±1 puts the
  pad's edge on the top surface's edge (``pad_centre_extent_m``). A pattern that keeps 2 mm from a
  block's edges keeps 2 mm from a dome's rim; its lines spread or close up with the extent.
- d: the pad centre's height above the surface beneath it, along the surface normal (m; negative:
  pressed in). On the surface point p(x, y) with unit normal n, the pad centre is p + d·n.

``to_surface`` reads d as the vertical height over the surface times n_z (the distance to the
tangent plane), the inverse of ``onto_surface`` exactly on a flat face (the block the
demonstrations are made on) and to first order in d × curvature elsewhere.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.phantoms.phantom import Phantom


def pad_centre_extent_m(phantom: Phantom, pad_size_m: np.ndarray) -> np.ndarray:
    """(x, y) half-range (m) of the pad centre that keeps the pad (``pad_size_m``, x, y) over the top surface."""
    extent = phantom.top_half_extent_m - np.asarray(pad_size_m, float)[:2] / 2
    if np.any(extent <= 0):
        raise ValueError(f"phantom '{phantom.name}': its top surface ({2 * phantom.top_half_extent_m} m) is "
                         f"smaller than the pad ({pad_size_m} m)")
    return extent


def to_surface(phantom: Phantom, pad_size_m: np.ndarray, xyz_m: np.ndarray) -> np.ndarray:
    """Phantom-frame pad centres (N, 3) m → (N, 3) (u, v, d): normalised position, height over the surface (m)."""
    xyz_m = np.asarray(xyz_m, float).reshape(-1, 3)
    fields = phantom.sample_fields(xyz_m[:, :2])
    return np.c_[xyz_m[:, :2] / pad_centre_extent_m(phantom, pad_size_m), (xyz_m[:, 2] - fields[0]) * fields[3]]


def onto_surface(phantom: Phantom, pad_size_m: np.ndarray, uvd: np.ndarray) -> np.ndarray:
    """(N, 3) (u, v, d) → phantom-frame pad centres (N, 3) m on ``phantom``: the surface point over
    (u, v) scaled to its extent, offset by d along its normal."""
    uvd = np.asarray(uvd, float).reshape(-1, 3)
    xy = uvd[:, :2] * pad_centre_extent_m(phantom, pad_size_m)
    fields = phantom.sample_fields(xy)
    surface = np.c_[xy, fields[0]]
    return surface + uvd[:, 2:3] * fields[1:4].T


def carry_path(xyz_m: np.ndarray, source: Phantom, target: Phantom, pad_size_m: np.ndarray) -> np.ndarray:
    """Phantom-frame pad centres (N, 3) on ``source`` → the same surface-relative path on ``target``
    (its phantom frame); unchanged when both are the same phantom."""
    if source.name == target.name:
        return np.asarray(xyz_m, float)
    return onto_surface(target, pad_size_m, to_surface(source, pad_size_m, xyz_m))
