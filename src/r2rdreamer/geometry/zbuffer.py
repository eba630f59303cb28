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

from r2rdreamer.geometry.camera import project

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
    uv = np.rint(project(K, p_cam[front])).astype(np.int64)
    offsets = disc_offsets(radius)
    u = (uv[:, None, 0] + offsets[None, :, 0]).reshape(-1)
    v = (uv[:, None, 1] + offsets[None, :, 1]).reshape(-1)
    point = np.repeat(front, len(offsets))
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    pix = torch.from_numpy(v[inside] * w + u[inside])
    point_t = torch.from_numpy(point[inside])
    spill = np.repeat(np.hypot(offsets[:, 0], offsets[:, 1])[None], len(front), axis=0).reshape(-1)[inside]
    z = torch.from_numpy((p_cam[point[inside], 2] * (1.0 + spill_penalty * spill)).astype(np.float32))
    zmin = torch.full((w * h,), float("inf")).scatter_reduce(0, pix, z, "amin")
    winner = z <= zmin[pix]
    index = torch.full((w * h,), EMPTY, dtype=torch.int64).scatter_reduce(
        0, pix[winner], point_t[winner], "amax")  # ties at equal depth: the higher index wins
    index = index.numpy().reshape(h, w)
    hit = index >= 0
    safe = np.where(hit, index, 0)
    rgb = np.where(hit[..., None], colors[safe], 0).astype(np.uint8)
    depth = np.where(hit, p_cam[safe, 2], 0.0).astype(np.float32)
    label = np.where(hit, labels[safe], EMPTY).astype(np.int32)
    return Splatted(rgb, depth, label, index)
