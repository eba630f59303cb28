"""Static feasibility tests of an edited scene, on the objects' lifted points (world frame, m):
footprint overlap on the table, staying on the table, staying in the camera's view."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.camera import TargetCamera


def footprint(points: np.ndarray, cell: float, grow: float) -> np.ndarray:
    """Sorted unique int64 keys of the ``cell``-sized xy grid cells under ``points (N, 3)``,
    grown by ``grow`` metres (a square dilation)."""
    ij = np.floor(np.asarray(points)[:, :2] / cell).astype(np.int64)
    r = int(np.ceil(grow / cell))
    if r > 0:
        d = np.arange(-r, r + 1)
        offsets = np.stack(np.meshgrid(d, d, indexing="ij"), axis=-1).reshape(-1, 2)
        ij = np.unique(ij, axis=0)
        ij = (ij[:, None, :] + offsets[None]).reshape(-1, 2)
    return np.unique(ij[:, 0] * 1_000_003 + ij[:, 1])


def overlapping_pairs(points: Mapping[int, np.ndarray], cell: float, clearance: float) -> set[tuple[int, int]]:
    """Object pairs ``(a, b)``, ``a < b``, whose footprints come closer than ``clearance`` while
    their height ranges overlap (one above the other at a distance does not count)."""
    cells = {k: footprint(p, cell, clearance / 2) for k, p in points.items() if len(p)}
    z = {k: (points[k][:, 2].min(), points[k][:, 2].max()) for k in cells}
    ids = sorted(cells)
    out = set()
    for n, a in enumerate(ids):
        for b in ids[n + 1:]:
            level = z[a][0] <= z[b][1] + clearance and z[b][0] <= z[a][1] + clearance
            if level and np.intersect1d(cells[a], cells[b], assume_unique=True).size:
                out.add((a, b))
    return out


def resting_pairs(points: Mapping[int, np.ndarray], cell: float, share: float = 0.1) -> set[tuple[int, int]]:
    """Object pairs ``(a, b)``, ``a < b``, where one rests on the other: their footprints share at
    least ``share`` of the smaller one's ``cell``-sized xy cells (a cloth draped over its rack).
    Two objects standing side by side touch at an edge at most, which this does not count."""
    cells = {k: footprint(p, cell, 0.0) for k, p in points.items() if len(p)}
    ids = sorted(cells)
    out = set()
    for n, a in enumerate(ids):
        for b in ids[n + 1:]:
            shared = np.intersect1d(cells[a], cells[b], assume_unique=True).size
            if shared >= share * min(cells[a].size, cells[b].size):
                out.add((a, b))
    return out


def off_table(points: np.ndarray, table: tuple[float, float, float, float], slack: float) -> bool:
    """Whether any of ``points (N, 3)`` lies outside the table box (grown by ``slack`` m) in xy."""
    x, y = points[:, 0], points[:, 1]
    x0, x1, y0, y1 = table
    return bool((x < x0 - slack).any() or (x > x1 + slack).any() or (y < y0 - slack).any() or (y > y1 + slack).any())


def fraction_in_view(points: np.ndarray, camera: TargetCamera) -> float:
    """Share of ``points (N, 3)`` in front of ``camera`` and inside its image."""
    if not len(points):
        return 1.0
    p = transform_points(invert(camera.T_world_cam), points)
    z = p[:, 2]
    front = z > 1e-6
    uv = (camera.K @ p[front].T).T
    uv = uv[:, :2] / uv[:, 2:3]
    w, h = camera.size
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    return float(inside.sum() / len(points))
