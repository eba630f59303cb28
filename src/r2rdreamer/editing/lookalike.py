"""Objects a camera cannot tell apart, found in a source demo's first frame.

Two identical cups or boxes are told apart in an image only by where they stand. When a demo
moves one of them, an edit that swaps their sides shows the same kind of scene with the other
one moving, and a policy trained on both sees two motions for one scene. ``editing.sampling.order``
keeps their order; ``order_warnings`` says when a source needs such a rule and has none.

An object's look is the median colour of its lifted points and the size of their cloud:
the two principal extents on the table plane and the height (5th to 95th percentile, metres,
world frame with z up). Partial point clouds of one shape seen from two places differ by a few
millimetres, so sizes are compared with a tolerance.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

COLOUR_TOL = 0.08  # largest per-channel difference of the median colours, in [0, 1]
SIZE_TOL_M = 0.015  # largest difference of each extent


@dataclass(frozen=True)
class ObjectLook:
    """``colour (3,)`` median RGB in [0, 1]; ``size (3,)`` the larger and smaller principal
    extents on the table plane and the height, in metres."""

    colour: np.ndarray
    size: np.ndarray


def object_look(points: np.ndarray, colours: np.ndarray) -> ObjectLook:
    """The look of one object's lifted points ``(N, 3)`` (world, m) and colours ``(N, 3)`` uint8."""
    points, colours = np.asarray(points, dtype=np.float64), np.asarray(colours)
    if points.ndim != 2 or points.shape[1] != 3 or colours.shape != points.shape:
        raise ValueError(f"points and colours must both be (N, 3), got {points.shape} and {colours.shape}")
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, _, axes = np.linalg.svd(xy, full_matrices=False) if len(xy) > 1 else (None, None, np.eye(2))
    along = xy @ axes.T
    span = np.percentile(along, 95, axis=0) - np.percentile(along, 5, axis=0)
    height = np.percentile(points[:, 2], 95) - np.percentile(points[:, 2], 5)
    return ObjectLook(np.median(colours, axis=0) / 255.0, np.array([span.max(), span.min(), height]))


def look_alike_pairs(looks: Mapping[int, ObjectLook], colour_tol: float = COLOUR_TOL,
                     size_tol: float = SIZE_TOL_M) -> list[tuple[int, int]]:
    """Pairs ``(a, b)``, ``a < b``, of objects whose colours and sizes agree within the tolerances."""
    ids = sorted(looks)
    return [(a, b) for i, a in enumerate(ids) for b in ids[i + 1:]
            if np.abs(looks[a].colour - looks[b].colour).max() <= colour_tol
            and np.abs(looks[a].size - looks[b].size).max() <= size_tol]


def order_warnings(looks: Mapping[int, ObjectLook], names: Mapping[int, str], pivots: Mapping[int, np.ndarray],
                   moved: Sequence[int], ordered: set[frozenset[str]]) -> list[str]:
    """One line per look-alike pair of which the demo moves at least one (``moved``: object ids
    a skill grasps or places) and no order rule names (``ordered``: the name pairs of
    ``editing.sampling.order``). The line gives the rule that keeps their source order along
    world y (``pivots``: object id -> its centre at the first frame, world, m)."""
    out = []
    for a, b in look_alike_pairs(looks):
        if not ({a, b} & set(moved)) or frozenset((names[a], names[b])) in ordered:
            continue
        first, second = (a, b) if pivots[a][1] <= pivots[b][1] else (b, a)
        out.append(f"{names[a]} and {names[b]} look alike (colour and size): an edit that swaps their sides shows "
                   f"the other one moving; keep their order with editing.sampling.order: "
                   f"[{{first: {names[first]}, second: {names[second]}, axis: y}}]")
    return out
