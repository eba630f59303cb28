"""Rigid 3D object templates for the ``flow`` tracker: fit, pose and check against a depth frame.

A template is an object's lifted points in its own frame at the prompt (``points (N, 3)``,
``colors (N, 3)``) and a pose ``T_world_obj``. Checking a pose against frame ``t``'s depth
classifies every projected point (``Visibility``): it *matches* (measured depth within
``tol``), is *occluded* (something is in front of it, or it is on the arm's pixels), or is
*contradicted* (the camera sees through where the point should be).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2rdreamer.geometry.camera import project, transform_points, unproject
from r2rdreamer.geometry.se3 import invert

DEPTH_TOL_M = 0.015
COLOR_TOL = 50  # max channel difference (8-bit) for a point to match in colour too


def lift_pixels(mask: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """World points ``(N, 3)`` and pixel ``(N, 2)`` ``(x, y)`` of ``mask``'s pixels with valid depth."""
    v, u = np.nonzero(mask & (depth > 0))
    uv = np.stack([u, v], 1).astype(np.float64)
    return transform_points(T_world_cam, unproject(K, uv, depth[v, u])), uv


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(4, 4)`` the rigid transform ``T`` minimising ``sum |T a_i - b_i|^2`` for ``(N, 3)`` points."""
    ca, cb = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cb - R @ ca
    return T


def ransac_rigid(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, iters: int = 64,
                 threshold: float = 0.01, min_inliers: int = 6) -> np.ndarray | None:
    """A rigid ``T (4, 4)`` with ``T a ~ b`` robust to outlier pairs (``(N, 3)`` each), refit on
    the largest inlier set; None with fewer than ``min_inliers`` consistent pairs."""
    if len(a) < min_inliers:
        return None
    best = None
    for _ in range(iters):
        idx = rng.choice(len(a), 3, replace=False)
        T = kabsch(a[idx], b[idx])
        inliers = np.linalg.norm(transform_points(T, a) - b, axis=1) < threshold
        if best is None or inliers.sum() > best.sum():
            best = inliers
    if best.sum() < min_inliers:
        return None
    return kabsch(a[best], b[best])


@dataclass(frozen=True)
class Visibility:
    """A template posed in frame ``t``: per point pixel ``(ui, vi)``, depth ``z`` (m), and the
    masks ``inside`` (in the image, in front of the camera), ``match``, ``contra`` and
    ``color_match`` (matches in depth and colour)."""

    ui: np.ndarray
    vi: np.ndarray
    z: np.ndarray
    inside: np.ndarray
    match: np.ndarray
    contra: np.ndarray
    color_match: np.ndarray

    @property
    def score(self) -> float:
        """How well the pose explains the frame: colour matches count 1, depth-only matches
        0.5, contradictions -2, per template point."""
        n = max(len(self.z), 1)
        return float(self.color_match.sum() + 0.5 * self.match.sum() - 2.0 * self.contra.sum()) / n

    @property
    def fit(self) -> float:
        """Matches among the points that could be checked (1 when none could)."""
        checked = (self.match | self.contra).sum()
        return float(self.match.sum() / checked) if checked else 1.0


def visibility(points: np.ndarray, colors: np.ndarray, T_world_obj: np.ndarray, K: np.ndarray,
               T_world_cam: np.ndarray, depth: np.ndarray, rgb: np.ndarray, robot: np.ndarray,
               tol: float = DEPTH_TOL_M) -> Visibility:
    """Check a template (``points (N, 3)`` object frame, ``colors (N, 3)``) posed at
    ``T_world_obj`` against one frame (``depth`` m, ``rgb``, ``robot`` pixels)."""
    h, w = depth.shape
    p_cam = transform_points(invert(T_world_cam) @ T_world_obj, points)
    z = p_cam[:, 2]
    front = z > 1e-3
    uv = np.full((len(points), 2), -1.0)
    uv[front] = project(K, p_cam[front])
    ui, vi = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
    inside = front & (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
    d = np.zeros(len(points))
    on_robot = np.ones(len(points), bool)
    col = np.zeros((len(points), 3))
    d[inside] = depth[vi[inside], ui[inside]]
    on_robot[inside] = robot[vi[inside], ui[inside]]
    col[inside] = rgb[vi[inside], ui[inside]]
    checkable = inside & (d > 0) & ~on_robot
    match = checkable & (np.abs(d - z) < tol)
    contra = checkable & (d > z + tol)
    color_match = match & (np.abs(col - colors).max(axis=1) < COLOR_TOL)
    return Visibility(ui, vi, z, inside, match, contra, color_match)
