"""Pinhole camera helpers (OpenCV axes: x right, y down, z forward)."""

from __future__ import annotations

import numpy as np


def look_at(eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam (4, 4)`` of an OpenCV camera at ``eye`` (world, m) looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("viewing direction is parallel to up")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def intrinsics_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """``K (3, 3)`` of a square-pixel camera with vertical field of view ``fovy_deg``.

    The principal point is the image centre in pixel-centre coordinates, ``((W-1)/2, (H-1)/2)``.
    """
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def project(K: np.ndarray, p_cam: np.ndarray) -> np.ndarray:
    """Project camera-frame points ``(*, 3)`` to pixels ``(*, 2)`` (points must have z > 0)."""
    p_cam = np.asarray(p_cam, dtype=np.float64)
    uv = p_cam[..., :2] / p_cam[..., 2:3]
    return uv * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])
