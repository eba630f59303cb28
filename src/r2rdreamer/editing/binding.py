"""Which sampled transform each skill follows (eq. 3's per-object transforms, with R2RGen-style
group-wise backtracking).

Every object ``k`` starts with its own variable ``obj:k`` (the transform of its initial pose).
A grasp follows the current variable of the object it grasps. A placement follows the
variable of the objects it puts its object onto; a placement on the table gets a fresh
variable ``place:i``. After a placement the placed object (and whatever rides on it) carries
that variable. When one placement rests on several objects (the plank on two pillars), their
variables must be one transform, so they are merged, and the merge reaches back to every
earlier skill that produced them: a skill whose objects a later skill fixes is never moved
independently. Objects resting on one another at the start are one group too. Each merged
group is sampled once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.editing.segments import GRASP, PLACE, Segment


def obj_var(k: int) -> str:
    return f"obj:{k}"


def place_var(i: int) -> str:
    return f"place:{i}"


def rigid_transform(offset: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """``(4, 4)`` world-frame transform that turns by ``offset[3:6]`` (roll, pitch, yaw, xyz
    Euler, rad) about ``pivot (3,)`` and then moves by ``offset[:3]`` (m)."""
    offset, pivot = np.asarray(offset, dtype=np.float64), np.asarray(pivot, dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", offset[3:6]).as_matrix()
    T[:3, 3] = pivot + offset[:3] - T[:3, :3] @ pivot
    return T


class _UnionFind:
    def __init__(self) -> None:
        self.parent: dict[str, str] = {}

    def find(self, v: str) -> str:
        self.parent.setdefault(v, v)
        while self.parent[v] != v:
            self.parent[v] = self.parent[self.parent[v]]
            v = self.parent[v]
        return v

    def union(self, a: str, b: str) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:  # keep the smaller name as root, so groups do not depend on merge order
            lo, hi = sorted((ra, rb), key=_var_order)
            self.parent[hi] = lo


def _var_order(v: str) -> tuple[int, int]:
    kind, k = v.split(":")
    return (0 if kind == "obj" else 1, int(k))


@dataclass(frozen=True)
class Binding:
    """Attributes:
        skill_group: segment index -> the group whose transform that skill follows (skills only;
            None for a grasp that grasped nothing known: it keeps the source pose).
        object_group: object id -> the group of its initial pose.
        groups: group root -> its member variables (sorted).
        placed: ``place:i`` variable -> the object that placement put down.
    """

    skill_group: dict[int, str | None]
    object_group: dict[int, str]
    groups: dict[str, tuple[str, ...]]
    placed: dict[str, int]


def bind(segments: list[Segment] | tuple[Segment, ...], objects: list[int],
         together: list[tuple[int, int]] = ()) -> Binding:
    """The transform groups of a parse, over task objects ``objects``; pairs in ``together``
    (objects resting on one another at the start) share their initial transform."""
    uf = _UnionFind()
    current = {k: obj_var(k) for k in objects}
    for k in objects:
        uf.find(current[k])
    for a, b in together:
        if a in current and b in current:
            uf.union(current[a], current[b])
    skill_var: dict[int, str | None] = {}
    placed: dict[str, int] = {}
    for i, s in enumerate(segments):
        if s.kind == GRASP:
            skill_var[i] = current.get(s.object) if s.object is not None else None
        elif s.kind == PLACE:
            targets = [current[k] for k in s.targets if k in current]
            if targets:
                for v in targets[1:]:
                    uf.union(targets[0], v)
                var = targets[0]
            else:
                var = place_var(i)
                uf.find(var)
                if s.object is not None:
                    placed[var] = s.object
            skill_var[i] = var
            for k in ((s.object,) if s.object is not None else ()) + tuple(s.riders):
                if k in current:
                    current[k] = var
    roots = {v: uf.find(v) for v in uf.parent}
    groups: dict[str, list[str]] = {}
    for v, r in roots.items():
        groups.setdefault(r, []).append(v)
    return Binding({i: (None if v is None else roots[v]) for i, v in skill_var.items()},
                   {k: roots[obj_var(k)] for k in objects},
                   {r: tuple(sorted(m, key=_var_order)) for r, m in sorted(groups.items(), key=lambda x: _var_order(x[0]))},
                   placed)
