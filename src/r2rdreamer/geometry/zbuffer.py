"""Z-buffer splatting of coloured, labelled point sets into a pinhole camera.

Each point covers its pixel, or with ``radius = r`` the disc of pixels within r + 0.5 pixels
of it; the nearest point wins every pixel. A point spilling onto a neighbouring pixel competes
with a depth raised by ``spill_penalty`` (relative, per pixel of offset), so on a continuous
surface every pixel keeps the point that projects into it and the disc only fills gaps.

The z-buffer is a compiled (numba) loop over points, linear in the number of splatted
samples; it can transform points on the fly and render over an earlier layer (a static
background rendered once per camera), which equals rendering everything in one pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np


EMPTY = -1


@dataclass(frozen=True)
class Splatted:
    """A rendered point set. Pixels hit by nothing: black rgb, depth 0, label and index -1.

    Attributes:
        rgb: ``uint8 (H, W, 3)``.
        depth: ``float32 (H, W)`` camera z in metres.
        label: ``int32 (H, W)`` label of the winning point (e.g. object id / robot / environment).
        index: ``int64 (H, W)`` index of the winning point in the input arrays (-1 where nothing
            or, when rendered ``over`` another layer, a point of that layer wins).
        score: ``float32 (H, W)`` the z-test value of the winner (its z raised by the spill
            penalty off its own pixel; inf = nothing), so later points can be rendered over it.
    """

    rgb: np.ndarray
    depth: np.ndarray
    label: np.ndarray
    index: np.ndarray
    score: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """``bool (H, W)``: pixels covered by some point."""
        return self.depth > 0


@numba.njit(cache=True, nogil=True)
def _zbuffer(p: np.ndarray, R: np.ndarray, t: np.ndarray, fx: float, fy: float, cx: float, cy: float,
             offsets: np.ndarray, spill: np.ndarray, disc_sizes: np.ndarray, radius: int, spacing: np.ndarray,
             spill_penalty: float, near: float, w: int, h: int, score: np.ndarray, z_own: np.ndarray) -> np.ndarray:
    """Flat ``(w * h,)`` index of the nearest point per pixel (-1 = none or an earlier layer);
    at equal score the later point wins. Points are mapped by ``R p + t`` into the camera
    first. Each covers its rounded projection plus the first ``disc_sizes[r]`` of ``offsets``
    (pixels, sorted by distance) for a disc of radius ``r``: ``radius``, or more when
    ``spacing`` (m; ``(1,)`` for every point or ``(N,)`` per point) spans more than the disc
    at the point's depth. Off its own pixel a point
    competes at a score raised by ``spill_penalty * spill`` (relative). ``score`` (the running
    z-test buffer, inf = empty) and ``z_own`` (the winner's own z) are updated in place."""
    index = np.full(w * h, -1, np.int64)
    r_max = disc_sizes.shape[0] - 1
    per_point = spacing.shape[0] > 1
    for i in range(p.shape[0]):
        x = R[0, 0] * p[i, 0] + R[0, 1] * p[i, 1] + R[0, 2] * p[i, 2] + t[0]
        y = R[1, 0] * p[i, 0] + R[1, 1] * p[i, 1] + R[1, 2] * p[i, 2] + t[1]
        z = R[2, 0] * p[i, 0] + R[2, 1] * p[i, 1] + R[2, 2] * p[i, 2] + t[2]
        if z <= near:
            continue
        u0 = int(np.rint(x / z * fx + cx))
        v0 = int(np.rint(y / z * fy + cy))
        r = radius
        s = spacing[i] if per_point else spacing[0]
        if s > 0.0:
            r = max(r, min(r_max, int(np.ceil(0.5 * (s * fx / z - 1.0) - 1e-6))))  # 1e-6: a pixel seen as it was stays one
        for k in range(disc_sizes[r]):
            u, v = u0 + offsets[k, 0], v0 + offsets[k, 1]
            if 0 <= u < w and 0 <= v < h:
                zk = z * (1.0 + spill_penalty * spill[k])
                pix = v * w + u
                if zk <= score[pix]:
                    score[pix] = zk
                    z_own[pix] = z
                    index[pix] = i
    return index


@numba.njit(cache=True, nogil=True)
def _gather(index: np.ndarray, colors: np.ndarray, labels: np.ndarray, rgb: np.ndarray, label: np.ndarray) -> None:
    """Write the colour ``(P, 3)`` and label ``(P,)`` of each pixel's winning point in place."""
    for pix in range(index.shape[0]):
        i = index[pix]
        if i >= 0:
            rgb[pix, 0], rgb[pix, 1], rgb[pix, 2] = colors[i, 0], colors[i, 1], colors[i, 2]
            label[pix] = labels[i]


MAX_ADAPTIVE_RADIUS = 8  # px: the largest disc ``spacing`` may ask for


def disc_offsets(radius: int) -> np.ndarray:
    """``(k, 2)`` integer pixel offsets ``(du, dv)`` of the pixels whose centres lie within
    ``radius + 0.5`` pixels, nearest first: radius 1 is the 3x3 neighbourhood, radius 2 a
    21-pixel disc."""
    r = int(radius)
    du, dv = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1))
    keep = du**2 + dv**2 < (r + 0.5) ** 2
    offsets = np.stack([du[keep], dv[keep]], axis=1)
    return offsets[np.argsort(np.hypot(offsets[:, 0], offsets[:, 1]), kind="stable")]


def _discs(r_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets of the radius-``r_max`` disc (nearest first), their distances, and how many of
    them the disc of each radius ``0..r_max`` covers."""
    offsets = disc_offsets(r_max)
    spill = np.hypot(offsets[:, 0], offsets[:, 1])
    sizes = np.array([int((spill < r + 0.5).sum()) for r in range(r_max + 1)], np.int64)
    return offsets, spill, sizes


def splat(points: np.ndarray, K: np.ndarray, size: tuple[int, int], colors: np.ndarray | None = None,
          labels: np.ndarray | None = None, radius: int = 0, near: float = 1e-3,
          spill_penalty: float = 0.02, T_cam_points: np.ndarray | None = None,
          over: Splatted | None = None, spacing: float | np.ndarray = 0.0) -> Splatted:
    """Render points into a camera with a z-buffer.

    Args:
        points: ``(N, 3)`` points in the camera frame (metres, OpenCV axes), or in any frame
            ``a`` with ``T_cam_points = T_cam_a (4, 4)`` (applied inside the z-buffer loop, so
            no transformed copy is made).
        K: ``(3, 3)`` intrinsics.
        size: ``(width, height)`` in pixels.
        colors: ``(N, 3)`` uint8 (default white).
        labels: ``(N,)`` integer labels (default 0).
        radius: splat radius in pixels (0 = one pixel per point).
        near: points with ``z <= near`` are behind the camera and dropped.
        spill_penalty: relative depth added per pixel of offset when a point covers a
            neighbouring pixel (the returned depth is always the point's own z).
        over: a rendering of earlier points in the same camera (e.g. a static background
            rendered once); the result equals rendering those points followed by these.
        spacing: typical distance between neighbouring surface samples (m), e.g. of a
            robot's mesh samples; each point then covers at least the disc its spacing spans
            at its depth (up to ``MAX_ADAPTIVE_RADIUS`` px), so sparse samples close up near
            the camera without growing far away. 0 = off. An ``(N,)`` array gives each point
            its own footprint, e.g. the size of the source pixel it was lifted from
            (source depth / source focal length), so a point covers in the target what its
            pixel covered in the source.
    """
    points = np.asarray(points)
    if points.dtype not in (np.float32, np.float64):
        points = points.astype(np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    n = len(points)
    colors = np.full((n, 3), 255, np.uint8) if colors is None else np.asarray(colors, np.uint8)
    labels = np.zeros(n, np.int32) if labels is None else np.asarray(labels, np.int32)
    if colors.shape != (n, 3) or labels.shape != (n,):
        raise ValueError(f"colors (N, 3) and labels (N,) must match {n} points: {colors.shape}, {labels.shape}")
    w, h = int(size[0]), int(size[1])
    T = np.eye(4) if T_cam_points is None else np.asarray(T_cam_points, np.float64)
    if over is None:
        score, depth = np.full(w * h, np.inf, np.float32), np.zeros(w * h, np.float32)
        rgb, label = np.zeros((w * h, 3), np.uint8), np.full(w * h, EMPTY, np.int32)
    else:
        if over.depth.shape != (h, w):
            raise ValueError(f"layer {over.depth.shape} differs from size {(h, w)}")
        score, depth = over.score.reshape(-1).copy(), over.depth.reshape(-1).copy()
        rgb, label = over.rgb.reshape(-1, 3).copy(), over.label.reshape(-1).copy()
    spacing = np.ascontiguousarray(np.atleast_1d(np.asarray(spacing, np.float64)))
    if spacing.ndim != 1 or (len(spacing) != 1 and len(spacing) != n):
        raise ValueError(f"spacing must be a number or ({n},), got {spacing.shape}")
    offsets, spill, sizes = _discs(max(int(radius), MAX_ADAPTIVE_RADIUS if (spacing > 0).any() else 0))
    flat_index = _zbuffer(np.ascontiguousarray(points), np.ascontiguousarray(T[:3, :3]), T[:3, 3].copy(),
                          float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), offsets, spill, sizes,
                          int(radius), spacing, float(spill_penalty), float(near), w, h, score, depth)
    _gather(flat_index, colors, labels, rgb, label)
    return Splatted(rgb.reshape(h, w, 3), depth.reshape(h, w), label.reshape(h, w), flat_index.reshape(h, w),
                    score.reshape(h, w))
