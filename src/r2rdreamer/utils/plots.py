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


def success_plot(series: dict[str, list[tuple[float, float, float, float]]], path: Path, title: str = "",
                 size: tuple[int, int] = (640, 400)) -> None:
    """Success rate against the number of source demos, one colour per series.

    Args:
        series: name -> points ``(source demos, rate, ci_low, ci_high)``, rates in [0, 1]; a
            series with several points is joined by a line, every point has its interval bar.
        path: the PNG written. The x axis is logarithmic (1 to the largest count).
    """
    w, h = size
    left, right, top, bottom = 60, 20, 40, 50
    img = np.full((h, w, 3), 255, np.uint8)
    xmax = max((p[0] for pts in series.values() for p in pts), default=1.0)
    span = np.log(max(xmax, 2.0))

    def at(x: float, y: float) -> tuple[int, int]:
        return (int(left + np.log(max(x, 1.0)) / span * (w - left - right)), int(h - bottom - y * (h - top - bottom)))

    cv2.rectangle(img, at(1, 0), at(xmax, 1), (0, 0, 0), 1)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for y in (0.0, 0.25, 0.5, 0.75, 1.0):
        cv2.putText(img, f"{int(100 * y)}%", (8, at(1, y)[1] + 4), font, 0.4, (0, 0, 0), 1)
    ticks = sorted({p[0] for pts in series.values() for p in pts})
    for x in ticks:
        cv2.putText(img, f"{x:g}", (at(x, 0)[0] - 6, h - bottom + 18), font, 0.4, (0, 0, 0), 1)
    cv2.putText(img, "source demos", (w // 2 - 50, h - 12), font, 0.45, (0, 0, 0), 1)
    cv2.putText(img, title, (left, 24), font, 0.5, (0, 0, 0), 1)
    colours = [(200, 80, 20), (30, 30, 220), (40, 150, 40), (150, 40, 150)]
    for i, (name, pts) in enumerate(series.items()):
        c = colours[i % len(colours)]
        pts = sorted(pts)
        if len(pts) > 1:
            cv2.polylines(img, [np.array([at(x, r) for x, r, _, _ in pts], np.int32)], False, c, 2)
        for x, r, lo, hi in pts:
            cv2.line(img, at(x, lo), at(x, hi), c, 1)
            cv2.circle(img, at(x, r), 5 + 4 * i, c, -1 if i == 0 else 2)  # rings stay visible over dots
        cv2.putText(img, name, (w - right - 230, top + 18 + 18 * i), font, 0.45, c, 1)
    cv2.imwrite(str(path), img)
