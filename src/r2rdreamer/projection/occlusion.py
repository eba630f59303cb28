"""The paper's occlusion operators (section 3.2), each a pure function.

Notation: P^k are an object's (edited) points, B_delta its backside proxy, Pi the projection
into the target camera, S(.) the image support of a projected set. All points are in the
target camera frame (metres, OpenCV axes) unless a function says otherwise.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import minimum_filter
from scipy.spatial import ConvexHull, QhullError

from r2rdreamer.geometry.camera import project
from r2rdreamer.geometry.zbuffer import splat


def hidden_point_removal(p_cam: np.ndarray, gamma: float = 2.0, max_points: int = 3000) -> np.ndarray:
    """``bool (N,)``: points of ``p_cam (N, 3)`` visible from the camera origin (Katz et al.'s HPR:
    spherical flipping with radius ``R = max|p| * 10**gamma`` and a convex hull).

    Clouds larger than ``max_points`` are voxel-downsampled first (one representative per
    voxel, the voxel size grown until at most ``max_points`` remain) and every point inherits
    its voxel's visibility: the hull is the cost, and neighbouring points share visibility."""
    p = np.asarray(p_cam, dtype=np.float64)
    if len(p) > max_points:
        keys, first = _voxel_representatives(p, max_points)
        return _hpr(p[first], gamma)[keys]
    return _hpr(p, gamma)


def _voxel_representatives(p: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """(voxel index of every point ``(N,)``, index of one representative per voxel ``(V,)``)."""
    extent = float(np.ptp(p, axis=0).max()) or 1.0
    size = extent / np.cbrt(max_points)
    while True:
        cells = np.floor((p - p.min(axis=0)) / size).astype(np.int64)
        dims = cells.max(axis=0) + 1
        keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]  # one integer per voxel
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        if len(first) <= max_points:
            return inverse.reshape(-1), first
        size *= 1.25


def _hpr(p: np.ndarray, gamma: float) -> np.ndarray:
    visible = np.zeros(len(p), bool)
    if len(p) < 4:
        visible[:] = True
        return visible
    norm = np.linalg.norm(p, axis=1, keepdims=True)
    radius = norm.max() * 10.0**gamma
    flipped = p + 2.0 * (radius - norm) * p / np.maximum(norm, 1e-12)
    try:
        hull = ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
    except QhullError:  # degenerate (e.g. coplanar with the eye): keep everything
        visible[:] = True
        return visible
    vertices = hull.vertices[hull.vertices < len(p)]
    visible[vertices] = True
    return visible


def backside_proxy(p_world: np.ndarray, source_eye_world: np.ndarray, delta: float) -> np.ndarray:
    """``B_delta (N, 3)``: the source-visible surface pushed ``delta`` metres further along the
    source camera's viewing rays (world frame, before the object's edit is applied)."""
    p = np.asarray(p_world, dtype=np.float64)
    rays = p - np.asarray(source_eye_world, dtype=np.float64)
    return p + delta * rays / np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-12)


def camvis(p_cam: np.ndarray, b_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], radius: int,
           gamma: float = 2.0) -> np.ndarray:
    """``bool (N,)``: CamVis (eq. camvis): HPR-visible points not behind any backside-proxy
    point that projects within ``radius`` pixels (Chebyshev) of them."""
    visible = hidden_point_removal(p_cam, gamma)
    proxy = splat(b_cam, K, size)
    zmin = np.where(proxy.hit, proxy.depth, np.inf)
    zmin = minimum_filter(zmin, size=2 * radius + 1, mode="constant", cval=np.inf)
    w, h = size
    front = p_cam[:, 2] > 0
    uv = np.full((len(p_cam), 2), -1)
    uv[front] = np.rint(project(K, p_cam[front])).astype(int)
    inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    in_front = np.zeros(len(p_cam), bool)
    in_front[inside] = p_cam[inside, 2] <= zmin[uv[inside, 1], uv[inside, 0]]
    return visible & in_front


def self_occlusion_holes(p_cam: np.ndarray, trusted: np.ndarray, K: np.ndarray, size: tuple[int, int],
                         splat_radius: int = 1) -> np.ndarray:
    """``Q_self (H, W)``: the object's projected footprint minus the support of its trusted
    (CamVis) points (eq. occlusion_operator)."""
    footprint = splat(p_cam, K, size, radius=splat_radius).hit
    supported = splat(p_cam[trusted], K, size, radius=splat_radius).hit if trusted.any() else np.zeros_like(footprint)
    return footprint & ~supported


def external_occlusion_ring(footprint: np.ndarray, scale: float = 0.15, min_px: int = 2) -> np.ndarray:
    """``Q_ext (H, W)``: the ring outside an object's polygon (convex hull of its footprint),
    dilated by ``scale`` times the object's image size (square root of its area)."""
    if not footprint.any():
        return np.zeros_like(footprint)
    v, u = np.nonzero(footprint)
    hull = cv2.convexHull(np.stack([u, v], axis=1).astype(np.int32))
    polygon = np.zeros(footprint.shape, np.uint8)
    cv2.fillConvexPoly(polygon, hull, 1)
    grow = max(min_px, int(round(scale * np.sqrt(polygon.sum()))))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1))
    return (cv2.dilate(polygon, kernel) > 0) & (polygon == 0)


def black_fill(control: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """``C = (1 - Q) * C~ + Q * 0`` (eq. black_fill) for ``control (H, W, 3)``, ``holes (H, W)``."""
    out = control.copy()
    out[holes] = 0
    return out
