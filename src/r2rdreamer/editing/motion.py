"""Free-space motion between edited skills: a lift-transfer-lower path in SE(3), retimed from
the source segment's speed, and the collision test of the arm (and what it carries) against
the other objects' lifted points.

Poses are ``T_world_ee (4, 4)``; heights are world z (up); metres, radians.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp


def path_length(T: np.ndarray, rot_weight: float) -> float:
    """Length of a pose sequence ``(N, 4, 4)``: metres travelled plus ``rot_weight`` m per
    radian turned."""
    T = np.asarray(T)
    if len(T) < 2:
        return 0.0
    lin = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1).sum()
    rel = np.einsum("nji,njk->nik", T[:-1, :3, :3], T[1:, :3, :3])
    ang = Rotation.from_matrix(rel).magnitude().sum()
    return float(lin + rot_weight * ang)


def _min_jerk(n: int) -> np.ndarray:
    s = np.arange(1, n + 1) / n
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def transit_pieces(T_a: np.ndarray, T_b: np.ndarray, z: float, rot_weight: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The three pieces of a lift-transfer-lower path as ``(from, to, length)``: straight up to
    height ``z``, across at ``z`` while turning, straight down to ``T_b``."""
    up_a, up_b = T_a.copy(), T_b.copy()
    up_a[2, 3] = max(z, T_a[2, 3])
    up_b[2, 3] = max(z, T_b[2, 3])
    turn = Rotation.from_matrix(T_a[:3, :3].T @ T_b[:3, :3]).magnitude()
    across = float(np.linalg.norm(up_b[:3, 3] - up_a[:3, 3])) + rot_weight * turn
    return [(T_a, up_a, up_a[2, 3] - T_a[2, 3]), (up_a, up_b, across), (up_b, T_b, up_b[2, 3] - T_b[2, 3])]


def transit(T_a: np.ndarray, T_b: np.ndarray, z: float, num: int, rot_weight: float = 0.1) -> np.ndarray:
    """``num`` poses ``(num, 4, 4)`` from just after ``T_a`` to exactly ``T_b``: up to ``z``,
    across (slerped orientation), down. Each piece has a min-jerk time profile; frames are
    shared by length."""
    pieces = [p for p in transit_pieces(T_a, T_b, z, rot_weight) if p[2] > 1e-6]
    if not pieces or num < 1:
        return np.repeat(T_b[None], max(num, 0), axis=0)
    lengths = np.array([p[2] for p in pieces])
    counts = np.maximum(1, np.floor(num * lengths / lengths.sum()).astype(int))
    while counts.sum() > num and counts.max() > 1:
        counts[np.argmax(counts)] -= 1
    counts[np.argmax(lengths)] += num - counts.sum()
    out = []
    for (A, B, _), n in zip(pieces, counts):
        if n <= 0:
            continue
        s = _min_jerk(int(n))
        T = np.tile(np.eye(4), (int(n), 1, 1))
        T[:, :3, 3] = A[:3, 3] + s[:, None] * (B[:3, 3] - A[:3, 3])
        T[:, :3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([A[:3, :3], B[:3, :3]])))(s).as_matrix()
        out.append(T)
    poses = np.concatenate(out)[:num]
    poses[-1] = T_b
    return poses


def retimed_frames(source_length: float, source_frames: int, new_length: float, speed: float, min_frames: int) -> int:
    """Frames of a regenerated motion: the new path at the source segment's mean speed (or at
    ``speed`` m/frame when the source barely moved)."""
    v = source_length / source_frames if source_frames > 0 and source_length > 0.02 else speed
    return max(min_frames, int(np.ceil(new_length / max(v, 1e-6))))


class Obstacles:
    """Other objects' points as KD-trees, for distance tests.

    Args:
        points: object id -> ``(N, 3)`` world points (already at their edited poses).
    """

    def __init__(self, points: Mapping[int, np.ndarray]) -> None:
        self.trees = {k: cKDTree(p) for k, p in points.items() if len(p)}
        self.boxes = {k: (p.min(axis=0), p.max(axis=0)) for k, p in points.items() if len(p)}

    def distance(self, query: np.ndarray, bound: float) -> float:
        """Smallest distance between any ``query (M, 3)`` point and any object point (``inf``
        when none is within ``bound``). Only query points inside an object's bounding box
        grown by ``bound`` reach its tree, so dense queries stay cheap."""
        best = np.inf
        for k, tree in self.trees.items():
            lo, hi = self.boxes[k]
            near = query[((query >= lo - bound) & (query <= hi + bound)).all(axis=1)]
            if len(near):
                d, _ = tree.query(near, k=1, distance_upper_bound=bound)
                best = min(best, float(d.min()))
        return best
