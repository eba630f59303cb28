"""Pinhole camera helpers (OpenCV axes: x right, y down, z forward; pixel centres at integers).

Depth is the z coordinate in the camera frame (metres), 0 = invalid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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


def _check_K(K: np.ndarray) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be (3, 3), got {K.shape}")
    return K


def project(K: np.ndarray, p_cam: np.ndarray) -> np.ndarray:
    """Project camera-frame points ``(*, 3)`` to pixels ``(*, 2)`` (points must have z > 0)."""
    K = _check_K(K)
    p_cam = np.asarray(p_cam, dtype=np.float64)
    if p_cam.shape[-1] != 3:
        raise ValueError(f"points must be (..., 3), got {p_cam.shape}")
    uv = p_cam[..., :2] / p_cam[..., 2:3]
    return uv * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])


def unproject(K: np.ndarray, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Camera-frame points ``(*, 3)`` of pixels ``uv (*, 2)`` at ``depth (*)`` metres (z)."""
    K = _check_K(K)
    uv = np.asarray(uv, dtype=np.float64)
    depth = np.asarray(depth, dtype=np.float64)
    if uv.shape[-1] != 2 or uv.shape[:-1] != depth.shape:
        raise ValueError(f"uv (..., 2) and depth (...) disagree: {uv.shape} vs {depth.shape}")
    x = (uv[..., 0] - K[0, 2]) / K[0, 0] * depth
    y = (uv[..., 1] - K[1, 2]) / K[1, 1] * depth
    return np.stack([x, y, depth], axis=-1)


def scaled_intrinsics(K: np.ndarray, src_size: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """``K (3, 3)`` of the image resized from ``src_size`` to ``size`` (``(width, height)``, px);
    pixel centres map onto pixel centres."""
    K = _check_K(K)
    sx, sy = size[0] / src_size[0], size[1] / src_size[1]
    out = K.astype(np.float64).copy()
    out[0, 0], out[0, 2] = K[0, 0] * sx, (K[0, 2] + 0.5) * sx - 0.5
    out[1, 1], out[1, 2] = K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5
    return out


@lru_cache(maxsize=8)
def _rays(fx: float, fy: float, cx: float, cy: float, width: int, height: int) -> np.ndarray:
    """``(H, W, 2)`` normalised image coordinates ``((u - cx) / fx, (v - cy) / fy)``, cached."""
    u = (np.arange(width, dtype=np.float64) - cx) / fx
    v = (np.arange(height, dtype=np.float64) - cy) / fy
    rays = np.stack(np.broadcast_arrays(u[None, :], v[:, None]), axis=-1)
    rays.setflags(write=False)
    return rays


def depth_to_points(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray | None = None,
                    mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lift a depth image to points.

    Args:
        depth: ``(H, W)`` metres, 0 = invalid.
        K: ``(3, 3)`` intrinsics.
        T_world_cam: ``(4, 4)``; points are returned in the world frame when given, else in
            the camera frame.
        mask: optional ``(H, W)`` bool selecting pixels (combined with valid depth).

    Returns:
        points ``(N, 3)`` float64 and their flat pixel indices ``(N,)`` (``v * W + u``), in
        row-major pixel order.
    """
    K = _check_K(K)
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {depth.shape}")
    h, w = depth.shape
    keep = depth > 0
    if mask is not None:
        if mask.shape != depth.shape:
            raise ValueError(f"mask {mask.shape} differs from depth {depth.shape}")
        keep &= mask
    flat = np.flatnonzero(keep)
    z = depth.reshape(-1)[flat].astype(np.float64)
    xy = _rays(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h).reshape(-1, 2)[flat] * z[:, None]
    points = np.concatenate([xy, z[:, None]], axis=1)
    if T_world_cam is not None:
        points = transform_points(T_world_cam, points)
    return points, flat


def transform_points(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Map points ``(*, 3)`` in frame ``b`` into frame ``a`` with ``T_a_b (4, 4)``."""
    T_a_b = np.asarray(T_a_b, dtype=np.float64)
    if T_a_b.shape != (4, 4):
        raise ValueError(f"T must be (4, 4), got {T_a_b.shape}")
    p_b = np.asarray(p_b, dtype=np.float64)
    return p_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


@dataclass(frozen=True)
class TargetCamera:
    """The camera the control video is rendered in: ``K (3, 3)``, ``T_world_cam (4, 4)``
    (OpenCV axes) and ``size = (width, height)`` in pixels."""

    K: np.ndarray
    T_world_cam: np.ndarray
    size: tuple[int, int]

    def resized(self, size: tuple[int, int] | None) -> "TargetCamera":
        """The same view at ``size = (width, height)`` px (the intrinsics scaled; None: unchanged).
        Rendering at the output size directly costs what the output has, not what the source has."""
        if size is None or tuple(size) == tuple(self.size):
            return self
        return TargetCamera(scaled_intrinsics(self.K, self.size, size), self.T_world_cam, (int(size[0]), int(size[1])))
