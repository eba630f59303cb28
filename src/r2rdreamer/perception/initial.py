"""A prompt's mask on its own frame, without a learned model (the ``flow`` backend's start).

- a mask prompt is taken as it is;
- a box runs OpenCV's GrabCut inside it (points, if any, are fixed as object / not object).
  With depth and intrinsics, the surface the object stands on is fitted to the depth around
  the box first: pixels in the box on that surface start as background, and pixels clearly
  above it are the object whatever their colour (a white box on a light table, whose shaded
  sides GrabCut alone drops). A flat object (a cloth) raises nothing and is GrabCut's alone.
  Pixels given as ``exclude`` (the arm) are never the object;
- points alone first grow a region from the positive points over pixels continuous in depth
  (when there is depth) and close in colour, never past a negative point's colour cluster;
  GrabCut then runs in that region's box, widened by half its size (where that box covers the
  whole frame, GrabCut has no background to model and the grown region is the mask).

A box GrabCut cannot run in is refused (exit 2) rather than taken as the mask.

The connected part holding the positive points (or the largest part) is kept.
"""

from __future__ import annotations

import cv2
import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.perception.base import ObjectPrompt

GRABCUT_ITERATIONS = 5
SEED_COLOR_TOL = 35
SEED_DEPTH_STEP_M = 0.006
MAX_SHARE = 0.25  # a points-only region stops at this share of the image
ON_SURFACE_M = 0.005  # a box pixel this close to the fitted support surface starts as background
RAISED_M = 0.012  # ... and one this far above it is the object
MIN_RING_POINTS = 20  # depth pixels around the box needed to fit the surface


def prompt_mask(prompt: ObjectPrompt, rgb: np.ndarray, depth: np.ndarray | None, where: str = "prompt",
                K: np.ndarray | None = None, exclude: np.ndarray | None = None) -> np.ndarray:
    """``bool (H, W)``: the object's pixels on ``prompt.frame`` (``rgb``, ``depth`` metres of that
    frame); ``K (3, 3)``: the camera's intrinsics (with depth: the box prompt's support surface);
    ``exclude``: ``bool (H, W)`` pixels that are not the object (the arm)."""
    if prompt.mask is not None:
        mask = prompt.mask.astype(bool)
    elif prompt.box is not None:
        height = support_height(depth, K, prompt.box) if depth is not None and K is not None else None
        mask = _grabcut(prompt, rgb, height=height, exclude=exclude)
        if mask is None:
            raise InputError("GrabCut cannot separate the object from its background: the box leaves no pixel "
                             "outside it to model the background (it covers the frame); draw it tighter, or give "
                             "points or a mask", where)
    else:
        seeded = _seeded(prompt, rgb, depth)
        mask = _grabcut(prompt, rgb, _widened_box(seeded, rgb.shape[:2]))
        if mask is None:  # the widened box covers the frame: the grown region is the segmentation
            mask = seeded
    mask = _keep_prompted_part(mask, prompt)
    if not mask.any():
        raise InputError("the prompt selects no pixels (move the points onto the object or widen the box)", where)
    return mask


def _points(prompt: ObjectPrompt, positive: bool) -> np.ndarray:
    if prompt.points is None:
        return np.zeros((0, 2), np.int64)
    keep = np.asarray(prompt.labels) == (1 if positive else 0)
    return np.round(np.asarray(prompt.points)[keep]).astype(np.int64)


def _widened_box(mask: np.ndarray, shape: tuple[int, int], grow: float = 0.5, min_px: int = 10
                 ) -> tuple[int, int, int, int]:
    h, w = shape
    ys, xs = np.nonzero(mask)
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    dx, dy = max(min_px, int(grow * (x1 - x0))), max(min_px, int(grow * (y1 - y0)))
    return max(0, x0 - dx), max(0, y0 - dy), min(w, x1 + dx), min(h, y1 + dy)


def support_height(depth: np.ndarray, K: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray | None:
    """``float (H, W)``: metres above the surface an object in ``box`` stands on (NaN without
    depth), the surface being the plane fitted (least squares, trimmed twice) to the depth of a
    ring around the box as wide as half the box; positive towards the camera. None when the
    ring has fewer than ``MIN_RING_POINTS`` depth pixels."""
    h, w = depth.shape
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    dx, dy = max(3, (x1 - x0) // 2), max(3, (y1 - y0) // 2)
    ring = np.zeros((h, w), bool)
    ring[max(0, y0 - dy):min(h, y1 + dy), max(0, x0 - dx):min(w, x1 + dx)] = True
    ring[y0:y1, x0:x1] = False
    ring &= depth > 0
    if ring.sum() < MIN_RING_POINTS:
        return None
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    points = rays * depth[..., None]  # camera frame, metres
    fit = points[ring]
    centre, normal = _plane(fit)
    for tol in (0.02, 0.008):  # refit to the points near the last fit (the surface, not what stands on it)
        keep = np.abs((fit - centre) @ normal) < tol
        if keep.sum() < 3:
            return None
        centre, normal = _plane(fit[keep])
    if normal @ centre > 0:  # towards the camera (at the origin)
        normal = -normal
    out = (points - centre) @ normal
    out[depth <= 0] = np.nan
    return out


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane of ``points (N, 3)``: a point on it and its unit normal."""
    centre = points.mean(0)
    return centre, np.linalg.svd(points - centre, full_matrices=False)[2][-1]


def _grabcut(prompt: ObjectPrompt, rgb: np.ndarray, box: tuple[float, float, float, float] | None = None,
             height: np.ndarray | None = None, exclude: np.ndarray | None = None) -> np.ndarray | None:
    """GrabCut's object pixels inside ``box`` (default the prompt's), or None where it cannot
    run (no background pixel outside the box, or no possible object pixel in it, to fit its
    colour models to). ``height``: ``support_height`` (see the module docstring); ``exclude``:
    pixels fixed as background."""
    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = (int(round(v)) for v in (box or prompt.box))
    gc = np.full((h, w), cv2.GC_BGD, np.uint8)
    gc[y0:y1, x0:x1] = cv2.GC_PR_FGD
    inside = gc == cv2.GC_PR_FGD
    raised = np.zeros((h, w), bool)
    if height is not None:
        with np.errstate(invalid="ignore"):
            flat, raised = inside & (height < ON_SURFACE_M), inside & (height > RAISED_M)
        if (inside & ~flat).any():  # a box wholly on the surface keeps GrabCut's colour-only start
            gc[flat] = cv2.GC_PR_BGD
        gc[raised] = cv2.GC_FGD
    if exclude is not None:
        gc[exclude] = cv2.GC_BGD
        raised &= ~exclude
    for x, y in _points(prompt, True):
        cv2.circle(gc, (int(x), int(y)), 2, int(cv2.GC_FGD), -1)
    for x, y in _points(prompt, False):
        cv2.circle(gc, (int(x), int(y)), 2, int(cv2.GC_BGD), -1)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # GrabCut's colour models start from k-means: make it reproducible
    bgr = np.ascontiguousarray(rgb[..., ::-1])
    try:
        cv2.grabCut(bgr, gc, None, bgd, fgd, GRABCUT_ITERATIONS, cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        return raised if raised.any() else None
    return (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)


def _seeded(prompt: ObjectPrompt, rgb: np.ndarray, depth: np.ndarray | None) -> np.ndarray:
    h, w = rgb.shape[:2]
    img = rgb.astype(np.float32)
    seeds = _points(prompt, True)
    palette = img[seeds[:, 1], seeds[:, 0]]
    negatives = _points(prompt, False)
    avoid = img[negatives[:, 1], negatives[:, 0]] if len(negatives) else np.zeros((0, 3), np.float32)
    own = np.abs(img[..., None, :] - palette).max(axis=-1).min(axis=-1)
    close = own < SEED_COLOR_TOL
    if len(avoid):
        close &= own < np.abs(img[..., None, :] - avoid).max(axis=-1).min(axis=-1)
    mask = np.zeros((h, w), bool)
    mask[seeds[:, 1], seeds[:, 0]] = True
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(max(h, w)):
        ring = cv2.dilate(mask.astype(np.uint8), kernel).astype(bool) & ~mask & close
        if depth is not None:
            mean = cv2.blur(np.where(mask, depth, 0).astype(np.float32), (3, 3))
            share = cv2.blur(mask.astype(np.float32), (3, 3))
            ring &= (depth > 0) & (np.abs(depth - mean / np.maximum(share, 1e-6)) < SEED_DEPTH_STEP_M)
        if not ring.any() or mask.mean() > MAX_SHARE:
            break
        mask |= ring
    return mask


def _keep_prompted_part(mask: np.ndarray, prompt: ObjectPrompt) -> np.ndarray:
    n, parts = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    if n <= 2:
        return mask
    seeds = _points(prompt, True)
    ids = {int(parts[y, x]) for x, y in seeds} - {0}
    if not ids:
        sizes = np.bincount(parts.ravel(), minlength=n)
        sizes[0] = 0
        ids = {int(sizes.argmax())}
    return np.isin(parts, list(ids))
