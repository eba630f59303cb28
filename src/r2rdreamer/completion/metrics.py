"""Image quality inside and outside masks: PSNR and SSIM against ground truth (uint8 RGB)."""

from __future__ import annotations

import cv2
import numpy as np

_C1, _C2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2


def masked_mse(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> tuple[float, int]:
    """(sum of squared errors over the masked pixels and channels, number of values)."""
    d = a[mask].astype(np.float64) - b[mask].astype(np.float64)
    return float((d * d).sum()), int(d.size)


def psnr_from_sse(sse: float, n: int) -> float:
    """PSNR (dB) of 8-bit images from a summed squared error over ``n`` values (inf if exact)."""
    if n == 0:
        return float("nan")
    mse = sse / n
    return float("inf") if mse == 0 else float(10 * np.log10(255.0**2 / mse))


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(H, W)`` SSIM of two uint8 RGB images (Gaussian window, sigma 1.5), channel mean."""
    x, y = a.astype(np.float64), b.astype(np.float64)

    def blur(z):
        return cv2.GaussianBlur(z, (11, 11), 1.5)

    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    s = ((2 * mx * my + _C1) * (2 * cxy + _C2)) / ((mx * mx + my * my + _C1) * (vx + vy + _C2))
    return s.mean(axis=2)
