"""Pictures of a PyBullet world with the CPU renderer (TinyRenderer): no display, no GPU needed."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def render_rgb(client: int, target_m=(0.48, 0.0, 0.12), distance_m: float = 0.75, yaw_deg: float = 60.0,
               pitch_deg: float = -28.0, width: int = 960, height: int = 720) -> np.ndarray:
    """An (height, width, 3) uint8 image of the world of ``client`` seen from an orbit camera."""
    import pybullet as p

    view = p.computeViewMatrixFromYawPitchRoll(list(target_m), distance_m, yaw_deg, pitch_deg, 0.0, 2,
                                               physicsClientId=client)
    projection = p.computeProjectionMatrixFOV(45.0, width / height, 0.02, 5.0, physicsClientId=client)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, projection, renderer=p.ER_TINY_RENDERER,
                                        lightDirection=[0.4, -0.3, 1.0], shadow=1, physicsClientId=client)
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]


def save_png(image: np.ndarray, path: str | Path) -> Path:
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path
