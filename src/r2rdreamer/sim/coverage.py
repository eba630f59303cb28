"""How much of a task's evaluation set the augmented placements cover.

A placement is ``{object name: T_world_obj (4, 4)}`` (an episode's initial object poses, as the
simulator provenance of a recorded or augmented demo holds them). Per object, the augmented
placements span a box in ``(x, y, yaw)``; an evaluation configuration is covered when every
object's pose lies inside its box. Yaw is compared on the circle: angles are taken relative to
the placements' circular mean, in ``(-pi, pi]``. World frame, metres, radians.

Objects that look alike (``Task.look_alikes``) are interchangeable: given their groups, both
the placements and the evaluation configurations name them by world y first
(``sim.tasks.base.by_position``), so a configuration with the two look-alikes swapped is as
covered as the one the placements show.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from r2rdreamer.sim.tasks.base import by_position

Placement = Mapping[str, np.ndarray]


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def pose_xy_yaw(T: np.ndarray) -> np.ndarray:
    """``(3,)`` an object pose's ``(x, y, yaw)``."""
    T = np.asarray(T, dtype=np.float64)
    return np.array([T[0, 3], T[1, 3], np.arctan2(T[1, 0], T[0, 0])])


def covered_ranges(placements: Iterable[Placement]) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Object name -> ``(low (3,), high (3,), yaw_centre)`` of its ``(x, y, yaw)`` over the
    placements; ``low`` / ``high`` yaw are relative to ``yaw_centre``."""
    poses: dict[str, list[np.ndarray]] = {}
    for p in placements:
        for name, T in p.items():
            poses.setdefault(name, []).append(pose_xy_yaw(T))
    out = {}
    for name, v in poses.items():
        v = np.asarray(v)
        centre = float(np.arctan2(np.sin(v[:, 2]).mean(), np.cos(v[:, 2]).mean()))
        rel = np.column_stack([v[:, :2], _wrap(v[:, 2] - centre)])
        out[name] = (rel.min(axis=0), rel.max(axis=0), centre)
    return out


def coverage(evaluation: Iterable[Placement], placements: Iterable[Placement], yaw_tol: float = 1e-6,
             look_alikes: Iterable[Sequence[str]] = ()) -> float:
    """Share of the ``evaluation`` configurations whose every object pose lies inside the
    ``(x, y, yaw)`` box the ``placements`` span for it (an object no placement has is not
    covered). ``look_alikes``: groups of interchangeable objects, matched by position."""
    groups = [tuple(g) for g in look_alikes]
    ranges = covered_ranges(by_position(p, groups) for p in placements)
    configs = [by_position(c, groups) for c in evaluation]
    inside = 0
    for config in configs:
        ok = True
        for name, T in config.items():
            if name not in ranges:
                ok = False
                break
            lo, hi, centre = ranges[name]
            p = pose_xy_yaw(T)
            p[2] = _wrap(p[2] - centre)
            ok &= bool((p[:2] >= lo[:2]).all() and (p[:2] <= hi[:2]).all() and lo[2] - yaw_tol <= p[2] <= hi[2] + yaw_tol)
        inside += ok
    return inside / len(configs) if configs else 0.0


def dataset_placements(path: Path) -> list[dict[str, np.ndarray]]:
    """The initial object poses of every episode of a dataset with simulator provenance
    (an augmented episode's with its edit applied, ``sim.provenance.start_state``)."""
    from r2rdreamer.io import open_dataset
    from r2rdreamer.sim.provenance import has_sim_block, start_state

    reader = open_dataset(Path(path))
    out = []
    for i in range(len(reader)):
        ep = reader.episode(i)
        if has_sim_block(ep.provenance.extra):
            out.append(start_state(ep).poses)
    return out


def dataset_revision(path: Path) -> int:
    """The task revision a simulator dataset was recorded under (its first episode's block,
    ``sim.provenance.task_revision``: 1 for a recording that names none)."""
    from r2rdreamer.io import open_dataset
    from r2rdreamer.sim.provenance import task_revision

    return task_revision(open_dataset(Path(path)).episode(0).provenance.extra)


def nearest_demo_distance(evaluation: Iterable[Placement], demos: Iterable[Placement],
                          look_alikes: Iterable[Sequence[str]] = ()) -> np.ndarray:
    """``(E,)`` per evaluation configuration, the distance in metres to its nearest demo
    configuration, a configuration's distance being the largest table-plane (x, y) distance
    of any one object between the two (so a demo is near only when every object is).
    ``look_alikes`` are matched by position, as in ``coverage``. Every configuration must name
    the same objects."""
    groups = [tuple(g) for g in look_alikes]
    configs = [by_position(c, groups) for c in evaluation]
    shown = [by_position(d, groups) for d in demos]
    if not configs:
        return np.zeros(0)
    if not shown:
        raise ValueError("nearest_demo_distance needs at least one demo configuration")
    names = sorted(configs[0])
    for c in configs + shown:
        if sorted(c) != names:
            raise ValueError(f"configurations name different objects: {sorted(c)} against {names}")

    def xy(cs: list) -> np.ndarray:  # (*, O, 2)
        return np.array([[np.asarray(c[n])[:2, 3] for n in names] for c in cs])

    e, d = xy(configs), xy(shown)
    per_object = np.linalg.norm(e[:, None] - d[None], axis=-1)  # (E, D, O)
    return per_object.max(axis=-1).min(axis=-1)
