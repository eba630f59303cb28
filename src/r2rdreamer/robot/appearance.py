"""Robot appearance from the source video: each surface sample takes the colour it had where a
source frame saw it (a z-test against the measured depth), so the rebuilt arm looks like the
real one; samples never seen keep their mesh material colour (or are dropped)."""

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


class RobotAppearance:
    """Running mean colour per surface sample over the frames that saw it."""

    def __init__(self, material_colors: np.ndarray) -> None:
        self.material = np.asarray(material_colors, np.uint8)
        self._sum = np.zeros(self.material.shape, np.float64)
        self._count = np.zeros(len(self.material), np.int64)

    def observe(self, points_world: np.ndarray, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray,
                T_world_cam: np.ndarray) -> None:
        colors, visible = observed_colors(points_world, rgb, depth, K, T_world_cam)
        self._sum[visible] += colors[visible]
        self._count[visible] += 1

    @property
    def seen(self) -> np.ndarray:
        """``bool (N,)``: samples some frame saw."""
        return self._count > 0

    def colors(self, current: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """``uint8 (N, 3)`` sample colours: those ``current`` (``observed_colors`` of the source
        frame being edited) saw, else the mean over observed frames, else the material colour.
        Shading changes as links turn, so a sample's own frame is its best colour."""
        out = self.material.copy()
        seen = self.seen
        out[seen] = np.rint(self._sum[seen] / self._count[seen, None]).astype(np.uint8)
        if current is not None:
            colors, visible = current
            out[visible] = colors[visible]
        return out
