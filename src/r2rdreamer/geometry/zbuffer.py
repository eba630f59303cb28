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

import numpy as np
import torch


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
    front = np.flatnonzero(p_cam[:, 2] > near)
    q = p_cam[front].astype(np.float32)
    u0 = np.rint(q[:, 0] / q[:, 2] * np.float32(K[0, 0]) + np.float32(K[0, 2])).astype(np.int64)
    v0 = np.rint(q[:, 1] / q[:, 2] * np.float32(K[1, 1]) + np.float32(K[1, 2])).astype(np.int64)
    offsets = disc_offsets(radius)
    if len(offsets) == 1:
        u, v, point, z = u0, v0, front, q[:, 2]
    else:
        u = (u0[:, None] + offsets[None, :, 0]).reshape(-1)
        v = (v0[:, None] + offsets[None, :, 1]).reshape(-1)
        point = np.repeat(front, len(offsets))
        spill = np.hypot(offsets[:, 0], offsets[:, 1]).astype(np.float32)
        z = (q[:, 2:3] * (1.0 + spill_penalty * spill[None, :])).reshape(-1)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    pix = v[inside] * w + u[inside]
    point, z = point[inside], np.ascontiguousarray(z[inside], dtype=np.float32)
    zmin = torch.full((w * h,), float("inf")).scatter_reduce(0, torch.from_numpy(pix), torch.from_numpy(z), "amin")
    winner = z <= zmin.numpy()[pix]
    flat_index = np.full(w * h, EMPTY, np.int64)
    flat_index[pix[winner]] = point[winner]  # equal depths: the later (higher) index is written last
    hit = flat_index >= 0
    won = flat_index[hit]
    rgb = np.zeros((w * h, 3), np.uint8)
    rgb[hit] = colors[won]
    depth = np.zeros(w * h, np.float32)
    depth[hit] = p_cam[won, 2]
    label = np.full(w * h, EMPTY, np.int32)
    label[hit] = labels[won]
    rgb, depth, label, index = rgb.reshape(h, w, 3), depth.reshape(h, w), label.reshape(h, w), flat_index.reshape(h, w)
    return Splatted(rgb, depth, label, index)
