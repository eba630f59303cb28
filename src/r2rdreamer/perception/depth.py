"""Depth when the sensor's is incomplete or missing.

- ``fill_holes``: small sensor drop-outs of measured depth (specular spots, edge shadows)
  filled from their valid neighbours. Bounded: only holes of at most ``max_area`` pixels, and
  no pixel further than ``max_distance`` px from valid depth, are filled; larger holes stay
  invalid (0) for the pipeline to treat as unknown.
- ``DepthEstimator``: a monocular depth model (transformers' depth-estimation classes, e.g.
  Depth Anything) from a local folder. Its output is relative: known only up to scale and
  shift, of depth or (most relative models) of inverse depth.
- ``align_to_robot``: the relative map made metric per frame with what is known exactly, the
  robot's depth rendered from its URDF, calibration and recorded joints: scale and shift fitted
  on the robot's pixels (its silhouette's edge pixels left out) by RANSAC over pixel pairs,
  inliers within 2 cm, refit by least squares; the residual there is reported in metres.
  The rendered robot hides what stands in front of it and its splat fills gaps between links,
  so a share of its pixels do not show the robot: hence the robust fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.utils.device import pick_device

SPACES = ("depth", "disparity")
MIN_ROBOT_PIXELS = 50
RANSAC_ITERATIONS = 200
INLIER_M = 0.02


def fill_holes(depth: np.ndarray, max_area: int | None = None, max_distance: int = 8
               ) -> tuple[np.ndarray, np.ndarray]:
    """Fill small holes of ``depth`` (``float32 (H, W)`` m, 0 = invalid).

    Args:
        max_area: the largest hole (8-connected invalid pixels) filled; default 1/2000 of the
            image (154 px at 640x480).
        max_distance: rings of pixels filled inward from a hole's edge (each ring takes the mean
            of its valid 3x3 neighbours).

    Returns:
        the filled depth and ``bool (H, W)`` the pixels that were filled.
    """
    h, w = depth.shape
    max_area = max(1, h * w // 2000) if max_area is None else max_area
    invalid = depth <= 0
    n, parts, stats, _ = cv2.connectedComponentsWithStats(invalid.astype(np.uint8), connectivity=8)
    small = np.zeros(n, bool)
    small[1:] = stats[1:, cv2.CC_STAT_AREA] <= max_area
    todo = small[parts] & invalid
    out = depth.astype(np.float32).copy()
    filled = np.zeros((h, w), bool)
    for _ in range(max_distance):
        if not todo.any():
            break
        valid = (out > 0).astype(np.float32)
        total = cv2.boxFilter(out * valid, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        count = cv2.boxFilter(valid, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        ring = todo & (count > 0)
        out[ring] = total[ring] / count[ring]
        filled |= ring
        todo &= ~ring
    return out, filled


@dataclass(frozen=True)
class Alignment:
    """``metric = scale * relative + shift`` (space ``depth``) or ``1 / metric = ...``
    (``disparity``); residual: median |metric - robot depth| over the robot's inlier pixels (m)."""

    scale: float
    shift: float
    space: str
    residual_m: float
    pixels: int

    def apply(self, relative: np.ndarray) -> np.ndarray:
        """``float32 (H, W)`` metres, 0 where the mapped value is not a positive depth."""
        v = self.scale * relative.astype(np.float64) + self.shift
        if self.space == "disparity":
            v = np.where(v > 1e-6, 1.0 / np.maximum(v, 1e-6), 0.0)
        return np.where(v > 0, v, 0.0).astype(np.float32)


def align_to_robot(relative: np.ndarray, robot_depth: np.ndarray, space: str = "disparity",
                   max_depth: float = 20.0) -> Alignment:
    """Fit a relative map to metric depth on the robot's pixels.

    Args:
        relative: ``(H, W)`` the model's output; robot_depth: ``(H, W)`` the robot's rendered
            depth (m; 0 or inf where the robot is not).
        space: what ``relative`` is affine in: ``depth`` or ``disparity`` (inverse depth).
    """
    if space not in SPACES:
        raise InputError(f"space must be one of {SPACES}, got {space!r}", "depth.space")
    on = np.isfinite(robot_depth) & (robot_depth > 0) & (robot_depth < max_depth) & np.isfinite(relative)
    inner = cv2.erode(on.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)  # silhouette edges mix surfaces
    if inner.sum() >= MIN_ROBOT_PIXELS:
        on = inner
    if on.sum() < MIN_ROBOT_PIXELS:
        raise InputError(f"the robot covers {int(on.sum())} pixels of this frame: too few to align estimated depth "
                         f"(needs {MIN_ROBOT_PIXELS})")
    x = relative[on].astype(np.float64)
    z = robot_depth[on].astype(np.float64)
    y = 1.0 / z if space == "disparity" else z
    rng = np.random.default_rng(0)
    best = None
    for _ in range(RANSAC_ITERATIONS):  # two pixels fix scale and shift; count pixels within INLIER_M in metres
        i, j = rng.choice(len(x), 2, replace=False)
        if abs(x[i] - x[j]) < 1e-9:
            continue
        a = (y[i] - y[j]) / (x[i] - x[j])
        inliers = np.abs(Alignment(a, y[i] - a * x[i], space, 0.0, 0).apply(x) - z) < INLIER_M
        if best is None or inliers.sum() > best.sum():
            best = inliers
    if best is None or best.sum() < MIN_ROBOT_PIXELS // 2:
        raise InputError("the estimated depth does not fit the robot's rendered depth (no consistent scale and shift)")
    for _ in range(3):  # least squares on the inliers, then the inliers of that fit
        A = np.stack([x[best], np.ones(best.sum())], axis=1)
        (a, b), *_ = np.linalg.lstsq(A, y[best], rcond=None)
        fit = Alignment(float(a), float(b), space, 0.0, int(best.sum()))
        best = np.abs(fit.apply(x) - z) < INLIER_M
    residual = float(np.median(np.abs(fit.apply(x[best]) - z[best])))
    return Alignment(fit.scale, fit.shift, space, residual, fit.pixels)


class DepthEstimator:
    """A monocular depth model from a local folder (``AutoModelForDepthEstimation`` +
    ``AutoImageProcessor``: Depth Anything, DPT, ...); ``device`` ``auto`` = CUDA when present."""

    def __init__(self, model_dir: Path, device: str = "auto") -> None:
        from transformers import AutoImageProcessor, AutoModelForDepthEstimation

        model_dir = Path(model_dir)
        if not (model_dir / "config.json").is_file():
            raise InputError("not a depth-estimation model folder (needs config.json, the weights and the image "
                             "processor's preprocessor_config.json)", str(model_dir))
        try:
            self.processor = AutoImageProcessor.from_pretrained(model_dir)
            self.model = AutoModelForDepthEstimation.from_pretrained(model_dir).eval()
        except (OSError, ValueError) as err:
            raise InputError(f"cannot load the depth model: {str(err).splitlines()[0][:200]}", str(model_dir)) from None
        self.device = pick_device(device)
        self.model.to(self.device)

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """``float32 (H, W)`` the model's relative output for ``uint8 (H, W, 3)``."""
        import torch

        inputs = self.processor(images=rgb, return_tensors="pt").to(self.device)
        with torch.no_grad():
            out = self.model(**inputs)
        h, w = rgb.shape[:2]
        post = self.processor.post_process_depth_estimation(out, target_sizes=[(h, w)])
        return post[0]["predicted_depth"].float().cpu().numpy()
