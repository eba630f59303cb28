"""Z-buffer splatting of coloured, labelled point sets into a pinhole camera.

Each point covers its pixel, or with ``radius = r`` the disc of pixels within r + 0.5 pixels
of it; the nearest point wins every pixel. A point spilling onto a neighbouring pixel competes
with a depth raised by ``spill_penalty`` (relative, per pixel of offset), so on a continuous
surface every pixel keeps the point that projects into it and the disc only fills gaps. The per-pixel minimum is a
``scatter_reduce`` over flat pixel indices (torch, already a dependency through lerobot), so
the cost is linear in the number of splatted samples.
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
        index: ``int64 (H, W)`` index of the winning point in the input arrays.
    """

    rgb: np.ndarray
    depth: np.ndarray
    label: np.ndarray
    index: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """``bool (H, W)``: pixels covered by some point."""
        return self.index >= 0


@numba.njit(cache=True, nogil=True)
def _zbuffer(p: np.ndarray, fx: float, fy: float, cx: float, cy: float, offsets: np.ndarray,
             spill: np.ndarray, spill_penalty: float, near: float, w: int, h: int) -> np.ndarray:
    """Flat ``(w * h,)`` index of the nearest point per pixel (-1 = none); at equal depth the
    later point wins. Each point covers its rounded projection plus ``offsets`` (pixels), at a
    depth raised by ``spill_penalty * spill`` (relative) off its own pixel."""
    depth = np.full(w * h, np.inf)
    index = np.full(w * h, -1, np.int64)
    for i in range(p.shape[0]):
        z = p[i, 2]
        if z <= near:
            continue
        u0 = int(np.rint(p[i, 0] / z * fx + cx))
        v0 = int(np.rint(p[i, 1] / z * fy + cy))
        for k in range(offsets.shape[0]):
            u, v = u0 + offsets[k, 0], v0 + offsets[k, 1]
            if 0 <= u < w and 0 <= v < h:
                zk = z * (1.0 + spill_penalty * spill[k])
                pix = v * w + u
                if zk <= depth[pix]:
                    depth[pix] = zk
                    index[pix] = i
    return index


@numba.njit(cache=True, nogil=True)
def _gather(index: np.ndarray, colors: np.ndarray, z: np.ndarray, labels: np.ndarray):
    """Per-pixel rgb ``(P, 3)``, depth ``(P,)`` and label ``(P,)`` of the winning points."""
    n = index.shape[0]
    rgb = np.zeros((n, 3), np.uint8)
    depth = np.zeros(n, np.float32)
    label = np.full(n, EMPTY, np.int32)
    for pix in range(n):
        i = index[pix]
        if i >= 0:
            rgb[pix, 0], rgb[pix, 1], rgb[pix, 2] = colors[i, 0], colors[i, 1], colors[i, 2]
            depth[pix] = z[i]
            label[pix] = labels[i]
    return rgb, depth, label


def disc_offsets(radius: int) -> np.ndarray:
    """``(k, 2)`` integer pixel offsets ``(du, dv)`` of the pixels whose centres lie within
    ``radius + 0.5`` pixels: radius 1 is the 3x3 neighbourhood, radius 2 a 21-pixel disc."""
    r = int(radius)
    du, dv = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1))
    keep = du**2 + dv**2 < (r + 0.5) ** 2
    return np.stack([du[keep], dv[keep]], axis=1)


def splat(p_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], colors: np.ndarray | None = None,
          labels: np.ndarray | None = None, radius: int = 0, near: float = 1e-3,
          spill_penalty: float = 0.02) -> Splatted:
    """Render points into a camera with a z-buffer.

    Args:
        p_cam: ``(N, 3)`` points in the camera frame (metres, OpenCV axes).
        K: ``(3, 3)`` intrinsics.
        size: ``(width, height)`` in pixels.
        colors: ``(N, 3)`` uint8 (default white).
        labels: ``(N,)`` integer labels (default 0).
        radius: splat radius in pixels (0 = one pixel per point).
        near: points with ``z <= near`` are behind the camera and dropped.
        spill_penalty: relative depth added per pixel of offset when a point covers a
            neighbouring pixel (the returned depth is always the point's own z).
    """
    p_cam = np.asarray(p_cam, dtype=np.float64)
    if p_cam.ndim != 2 or p_cam.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {p_cam.shape}")
    n = len(p_cam)
    colors = np.full((n, 3), 255, np.uint8) if colors is None else np.asarray(colors, np.uint8)
    labels = np.zeros(n, np.int32) if labels is None else np.asarray(labels, np.int32)
    if colors.shape != (n, 3) or labels.shape != (n,):
        raise ValueError(f"colors (N, 3) and labels (N,) must match {n} points: {colors.shape}, {labels.shape}")
    w, h = int(size[0]), int(size[1])
    offsets = disc_offsets(radius)
    spill = np.hypot(offsets[:, 0], offsets[:, 1])
    flat_index = _zbuffer(np.ascontiguousarray(p_cam), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                          float(K[1, 2]), offsets, spill, float(spill_penalty), float(near), w, h)
    rgb, depth, label = _gather(flat_index, colors, p_cam[:, 2].astype(np.float32), labels)
    rgb, depth, label, index = rgb.reshape(h, w, 3), depth.reshape(h, w), label.reshape(h, w), flat_index.reshape(h, w)
    return Splatted(rgb, depth, label, index)
