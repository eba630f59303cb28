"""Small plots written as PNG with OpenCV (no plotting library is a dependency)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def loss_plot(losses: list[float], path: Path, size: tuple[int, int] = (640, 360)) -> None:
    """The loss curve (raw in grey, running mean in blue, log scale) as a PNG."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    if len(losses) > 1:
        y = np.log10(np.maximum(np.asarray(losses, np.float64), 1e-8))
        k = max(1, len(y) // 50)
        smooth = np.convolve(y, np.ones(k) / k, mode="valid")
        lo, hi = float(y.min()), float(y.max()) + 1e-9

        def pts(v: np.ndarray, offset: int) -> np.ndarray:
            xs = 40 + (np.arange(len(v)) + offset) * (w - 60) / max(1, len(y) - 1)
            ys = h - 30 - (v - lo) * (h - 60) / (hi - lo)
            return np.stack([xs, ys], 1).astype(np.int32)

        cv2.polylines(img, [pts(y, 0)], False, (190, 190, 190), 1)
        cv2.polylines(img, [pts(smooth, k // 2)], False, (200, 80, 20), 2)
        cv2.putText(img, f"log10 loss {hi:.2f} .. {lo:.2f}, {len(y)} steps", (40, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (0, 0, 0), 1)
    cv2.imwrite(str(path), img)
