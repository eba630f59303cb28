"""Region growing for the ``flow`` tracker: what a rigid template cannot predict (an object's
faces unseen at the prompt, a deforming cloth) is added pixel ring by pixel ring.

A pixel joins an object when it is next to the object's mask, not the arm's, not the static
background, continuous in depth with its labelled neighbours, and closer in colour to this
object (its colours at the prompt) than to any other tracked object.

The static background is the anchor frame's image outside the objects and the arm
(``Background``; the camera must be static for it to mean anything): a pixel that still shows
it, in depth and colour, belongs to no object.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

BG_DEPTH_TOL_M = 0.01
BG_COLOR_TOL = 40
CONTINUITY_M = 0.006  # depth step between a grown pixel and the mean of its labelled neighbours
COLOR_TOL_OVER_BACKGROUND = 45  # colour tolerance where the background is known (and differs)
COLOR_TOL_UNKNOWN = 30  # where it is not (the objects' own footprints at the anchor frame)
MAX_COLORS = 200


@dataclass
class Background:
    """The static background seen at the anchor frame (``known``: where it was visible)."""

    depth: np.ndarray
    rgb: np.ndarray
    known: np.ndarray

    @classmethod
    def at(cls, depth: np.ndarray, rgb: np.ndarray, objects: np.ndarray, robot: np.ndarray) -> "Background":
        return cls(depth, rgb.astype(np.int16), ~objects & ~robot & (depth > 0))

    def foreground(self, depth: np.ndarray, rgb: np.ndarray) -> np.ndarray:
        """``bool (H, W)``: pixels that do not show the known background (unknown ones count)."""
        differs = (np.abs(depth - self.depth) > BG_DEPTH_TOL_M) | \
            (np.abs(rgb.astype(np.int16) - self.rgb).max(axis=2) > BG_COLOR_TOL)
        return ~self.known | differs


def _subsample(colors: np.ndarray) -> np.ndarray:
    return colors[:: max(1, len(colors) // MAX_COLORS)].astype(np.float32)


def _color_distance(pixels: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """``(N,)`` max-channel distance of each pixel ``(N, 3)`` to its nearest colour ``(M, 3)``."""
    if len(colors) == 0:
        return np.full(len(pixels), np.inf, np.float32)
    return np.abs(pixels[:, None, :] - colors[None]).max(axis=2).min(axis=1)


def grow(labels: np.ndarray, palettes: dict[int, np.ndarray], depth: np.ndarray, rgb: np.ndarray,
         free: np.ndarray, known_background: np.ndarray, steps: int = 3, known_only: frozenset[int] = frozenset()
         ) -> np.ndarray:
    """Grow every object's region of ``labels`` (``uint16 (H, W)``, changed in place and
    returned) by up to ``steps`` pixel rings into ``free`` pixels.

    Args:
        palettes: object id -> ``(M, 3)`` its colours at the prompt.
        depth: metres; rgb: ``uint8 (H, W, 3)``; free: ``bool`` pixels that may be taken (not
            the arm, valid depth, not background); known_background: where the background is known.
        known_only: objects that grow only where the background is known (not into the objects'
            footprints at the anchor frame: a held object must not take the table it left).
    """
    img = rgb.astype(np.float32)
    free = free & (labels == 0)
    subsampled = {i: _subsample(c) for i, c in palettes.items()}
    kernel = np.ones((3, 3), np.uint8)
    for i in palettes:
        mask = labels == i
        if mask.sum() < 5:
            continue
        for _ in range(steps):
            ring = cv2.dilate(mask.astype(np.uint8), kernel).astype(bool) & ~mask & free
            if i in known_only:
                ring &= known_background
            if not ring.any():
                break
            count = cv2.boxFilter(mask.astype(np.float32), -1, (3, 3), normalize=False)
            mean = cv2.boxFilter(np.where(mask, depth, 0).astype(np.float32), -1, (3, 3), normalize=False)
            v, u = np.nonzero(ring)
            ok = np.abs(depth[v, u] - mean[v, u] / np.maximum(count[v, u], 1)) < CONTINUITY_M
            px = img[v, u]
            own = _color_distance(px, subsampled[i])
            ok &= own < np.where(known_background[v, u], COLOR_TOL_OVER_BACKGROUND, COLOR_TOL_UNKNOWN)
            for j, colors in subsampled.items():
                if j != i:
                    ok &= own <= _color_distance(px, colors)
            if not ok.any():
                break
            mask[v[ok], u[ok]] = True
            labels[v[ok], u[ok]] = i
            free[v[ok], u[ok]] = False
    return labels
