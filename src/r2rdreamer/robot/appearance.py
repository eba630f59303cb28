"""Robot appearance from the source video: each surface sample takes the colour it had where a
source frame saw it (a z-test against the measured depth), so the rebuilt arm looks like the
real one; samples never seen keep their mesh material colour (or become holes, see
``ProjectionConfig.unseen_robot``).

Shading on a link depends on which way its surface faces, and an edited arm turns its links
to orientations the source frame did not show. So observations are kept per sample *and* per
direction of its world-frame normal (a fixed set of directions on the sphere); an edited
sample takes the observation whose normal direction is closest to its current one.
"""

from __future__ import annotations

import numpy as np

from r2rdreamer.geometry.camera import project, transform_points
from r2rdreamer.geometry.se3 import invert

VISIBLE_TOL_M = 0.01


def observed_colors(points_world: np.ndarray, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray,
                    T_world_cam: np.ndarray, tol: float = VISIBLE_TOL_M) -> tuple[np.ndarray, np.ndarray]:
    """Colours ``(N, 3)`` of samples ``(N, 3)`` in one frame and ``bool (N,)`` whether each was
    visible there (inside the image, in front, and its depth within ``tol`` of the measurement)."""
    h, w = depth.shape
    p_cam = transform_points(invert(T_world_cam), points_world)
    front = p_cam[:, 2] > 1e-3
    uv = np.full((len(p_cam), 2), -1)
    uv[front] = np.rint(project(K, p_cam[front])).astype(int)
    inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    visible = np.zeros(len(p_cam), bool)
    u, v = uv[inside, 0], uv[inside, 1]
    visible[inside] = np.abs(depth[v, u] - p_cam[inside, 2]) < tol
    colors = np.zeros((len(p_cam), 3), np.uint8)
    colors[visible] = rgb[uv[visible, 1], uv[visible, 0]]
    return colors, visible


def sphere_directions(n: int) -> np.ndarray:
    """``(n, 3)`` unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5**0.5) * i
    r = np.sqrt(1.0 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


class RobotAppearance:
    """Mean colour per surface sample and per normal direction, over the frames that saw it.

    Args:
        material_colors: ``uint8 (N, 3)`` fallback colours (the URDF materials).
        directions: number of normal-direction bins (1 = one mean colour per sample).
    """

    def __init__(self, material_colors: np.ndarray, directions: int = 32) -> None:
        self.material = np.asarray(material_colors, np.uint8)
        self.directions = sphere_directions(directions)
        n = len(self.material)
        self._sum = np.zeros((n, directions, 3), np.float32)
        self._count = np.zeros((n, directions), np.int32)
        self._table: tuple[np.ndarray, np.ndarray] | None = None

    def _bins(self, normals_world: np.ndarray | None) -> np.ndarray:
        if normals_world is None or len(self.directions) == 1:
            return np.zeros(len(self.material), np.int64)
        return np.argmax(np.asarray(normals_world) @ self.directions.T, axis=1)

    def observe(self, points_world: np.ndarray, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray,
                T_world_cam: np.ndarray, normals_world: np.ndarray | None = None) -> None:
        """Add one source frame: samples posed at ``points_world (N, 3)`` with unit normals
        ``normals_world (N, 3)`` (None: a single bin), its ``rgb``, metric ``depth`` and camera."""
        colors, visible = observed_colors(points_world, rgb, depth, K, T_world_cam)
        rows = np.flatnonzero(visible)
        bins = self._bins(normals_world)[rows]
        np.add.at(self._sum, (rows, bins), colors[rows].astype(np.float32))
        np.add.at(self._count, (rows, bins), 1)
        self._table = None

    @property
    def seen(self) -> np.ndarray:
        """``bool (N,)``: samples some frame saw."""
        return self._count.sum(axis=1) > 0

    def _means(self) -> tuple[np.ndarray, np.ndarray]:
        """``uint8 (N, D, 3)`` mean colour per sample and direction bin and ``bool (N, D)``
        where a bin has observations; kept until the next ``observe``."""
        if self._table is None:
            seen = self._count > 0
            mean = self._sum / np.maximum(self._count, 1)[..., None]
            self._table = (np.clip(np.rint(mean), 0, 255).astype(np.uint8), seen)
        return self._table

    def colors(self, normals_world: np.ndarray | None = None, index: np.ndarray | None = None) -> np.ndarray:
        """``uint8 (N, 3)`` sample colours for an arm whose samples now face ``normals_world
        (N, 3)``: the mean observation with the nearest normal direction (of all observations
        when ``normals_world`` is None), else the material colour. With ``index (M,)`` only
        those samples' colours, ``normals_world`` then being theirs ``(M, 3)``."""
        rows = np.arange(len(self.material)) if index is None else np.asarray(index)
        out = self.material[rows].copy()
        if normals_world is None:
            count = self._count[rows].sum(axis=1)
            seen = count > 0
            total = self._sum[rows[seen]].sum(axis=1) / count[seen][:, None]
            out[seen] = np.clip(np.rint(total), 0, 255).astype(np.uint8)
            return out
        table, valid = self._means()
        valid = valid[rows]
        seen = valid.any(axis=1)
        closeness = np.where(valid, np.asarray(normals_world) @ self.directions.T, -np.inf)
        best = np.argmax(closeness, axis=1)
        out[seen] = table[rows[seen], best[seen]]
        return out
