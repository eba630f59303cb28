"""The paper's occlusion operators (section 3.2), each a pure function.

Notation: P^k are an object's (edited) points, B_delta its backside proxy, Pi the projection
into the target camera, S(.) the image support of a projected set. All points are in the
target camera frame (metres, OpenCV axes) unless a function says otherwise.
"""

from __future__ import annotations

import cv2
import numba
import numpy as np
from scipy.ndimage import minimum_filter
from scipy.spatial import ConvexHull, QhullError

from r2rdreamer.geometry.camera import project
from r2rdreamer.geometry.zbuffer import disc_offsets, splat


HPR_MAX_POINTS = 600  # the hull is the cost; neighbouring points share visibility


def hidden_point_removal(p_cam: np.ndarray, gamma: float = 2.0, max_points: int = HPR_MAX_POINTS) -> np.ndarray:
    """``bool (N,)``: points of ``p_cam (N, 3)`` visible from the camera origin (Katz et al.'s HPR:
    spherical flipping with radius ``R = max|p| * 10**gamma`` and a convex hull).

    Clouds larger than ``max_points`` are voxel-downsampled first (one representative per
    voxel, the voxel size grown until at most ``max_points`` remain) and every point inherits
    its voxel's visibility."""
    p = np.asarray(p_cam, dtype=np.float64)
    if len(p) > max_points:
        group, first = voxel_groups(p, max_points)
        return _hpr(p[first], gamma)[group]
    return _hpr(p, gamma)


def voxel_groups(p: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Voxel downsampling of ``p (N, 3)`` to at most ``max_points`` voxels: the voxel of every
    point ``(N,)`` and the index of one representative point (the first) per voxel ``(V,)``.
    The first voxel size assumes a surface (area ~ extent^2) and grows by 25% until it fits."""
    lo, hi = p.min(axis=0), p.max(axis=0)
    extent = float((hi - lo).max()) or 1.0
    size = extent / np.sqrt(max_points)
    while True:
        dims = np.floor((hi - lo) / size).astype(np.int64) + 1
        if int(dims.prod()) > 1 << 24:  # a sparse, far-spread cloud: grow the voxels
            size *= 1.25
            continue
        group, first = _voxel_groups(p, lo, size, dims)
        if len(first) <= max_points:
            return group, first
        size *= 1.25


@numba.njit(cache=True, nogil=True)
def _voxel_groups(p: np.ndarray, lo: np.ndarray, size: float, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    slot = np.full(dims[0] * dims[1] * dims[2], -1, np.int64)
    group = np.empty(p.shape[0], np.int64)
    first = np.empty(p.shape[0], np.int64)
    count = 0
    for i in range(p.shape[0]):
        a = min(int((p[i, 0] - lo[0]) / size), dims[0] - 1)
        b = min(int((p[i, 1] - lo[1]) / size), dims[1] - 1)
        c = min(int((p[i, 2] - lo[2]) / size), dims[2] - 1)
        key = (a * dims[1] + b) * dims[2] + c
        if slot[key] < 0:
            slot[key] = count
            first[count] = i
            count += 1
        group[i] = slot[key]
    return group, first[:count]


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


PROXY_SLOPE = np.tan(np.deg2rad(70.0))  # steepest surface (normal vs ray) the proxy offset allows for


def backside_proxy(p_world: np.ndarray, source_eye_world: np.ndarray, delta: float, radius: int = 0,
                   focal_px: float | None = None) -> np.ndarray:
    """``B_delta (N, 3)``: the source-visible surface pushed further along the source camera's
    viewing rays (world frame, before the object's edit is applied).

    The offset is ``delta`` metres plus, with ``focal_px`` (the source camera's focal length)
    given, the depth change a surface up to ``PROXY_SLOPE`` oblique shows across CamVis's
    ``radius`` pixels at the point's distance: otherwise the proxy of a neighbouring pixel
    on an obliquely seen flat surface (a table-top object at a low camera angle) lies in
    front of the point itself and CamVis distrusts the whole surface."""
    p = np.asarray(p_world, dtype=np.float64)
    rays = p - np.asarray(source_eye_world, dtype=np.float64)
    dist = np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-12)
    offset = delta if focal_px is None else delta + radius * dist / focal_px * PROXY_SLOPE
    return p + offset * rays / dist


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


def camvis_self_holes(p_cam: np.ndarray, b_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], radius: int,
                      gamma: float = 2.0, splat_radius: int = 0) -> np.ndarray:
    """``Q_self (H, W)`` of one object in one compiled pass: the same pixels as
    ``self_occlusion_holes(p_cam, camvis(p_cam, b_cam, K, size, radius, gamma), K, size,
    splat_radius)`` without building the intermediate renderings."""
    p = np.ascontiguousarray(p_cam, dtype=np.float64)
    b = np.ascontiguousarray(b_cam, dtype=np.float64)
    visible = hidden_point_removal(p, gamma)
    return _camvis_self_holes(p, b, visible, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]),
                              int(size[0]), int(size[1]), int(radius), disc_offsets(splat_radius), 1e-3)


@numba.njit(cache=True, nogil=True)
def _row_min(a: np.ndarray, r: int) -> np.ndarray:
    """Minimum over each row's window of ``2r + 1`` pixels (clipped at the borders)."""
    h, w = a.shape
    out = np.empty_like(a)
    for v in range(h):
        for u in range(w):
            m = a[v, u]
            for uu in range(max(0, u - r), min(w, u + r + 1)):
                m = min(m, a[v, uu])
            out[v, u] = m
    return out


@numba.njit(cache=True, nogil=True)
def _camvis_self_holes(p, b, visible, fx, fy, cx, cy, w, h, r, offsets, near):
    zb = np.full((h, w), np.inf, np.float32)  # nearest proxy per pixel
    for i in range(b.shape[0]):
        z = b[i, 2]
        if z <= near:
            continue
        u, v = int(np.rint(b[i, 0] / z * fx + cx)), int(np.rint(b[i, 1] / z * fy + cy))
        if 0 <= u < w and 0 <= v < h and z <= zb[v, u]:
            zb[v, u] = z
    zmin = _row_min(np.ascontiguousarray(_row_min(zb, r).T), r).T  # separable (2r+1)^2 minimum
    footprint = np.zeros((h, w), np.bool_)
    supported = np.zeros((h, w), np.bool_)
    for i in range(p.shape[0]):
        z = p[i, 2]
        if z <= near:
            continue
        u, v = int(np.rint(p[i, 0] / z * fx + cx)), int(np.rint(p[i, 1] / z * fy + cy))
        trusted = visible[i] and 0 <= u < w and 0 <= v < h and z <= zmin[v, u]
        for k in range(offsets.shape[0]):
            uk, vk = u + offsets[k, 0], v + offsets[k, 1]
            if 0 <= uk < w and 0 <= vk < h:
                footprint[vk, uk] = True
                if trusted:
                    supported[vk, uk] = True
    return footprint & ~supported


def external_occlusion_ring(footprint: np.ndarray, scale: float = 0.15, min_px: int = 2) -> np.ndarray:
    """``Q_ext (H, W)``: the ring outside an object's polygon (convex hull of its footprint),
    dilated by ``scale`` times the object's image size (square root of its area), i.e. the
    pixels outside the polygon within that (Euclidean) distance of it."""
    rows = np.flatnonzero(footprint.any(axis=1))
    if not len(rows):
        return np.zeros_like(footprint)
    band = footprint[rows]
    left = band.argmax(axis=1)  # the hull of every row's end pixels is the hull of all pixels
    right = band.shape[1] - 1 - band[:, ::-1].argmax(axis=1)
    ends = np.concatenate([np.stack([left, rows], 1), np.stack([right, rows], 1)]).astype(np.int32)
    polygon = np.zeros(footprint.shape, np.uint8)
    cv2.fillConvexPoly(polygon, cv2.convexHull(ends), 1)
    grow = max(min_px, int(round(scale * np.sqrt(polygon.sum()))))
    distance = cv2.distanceTransform(1 - polygon, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return (distance <= grow + 0.5) & (polygon == 0)


def black_fill(control: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """``C = (1 - Q) * C~ + Q * 0`` (eq. black_fill) for ``control (H, W, 3)``, ``holes (H, W)``."""
    out = control.copy()
    out[holes] = 0
    return out
