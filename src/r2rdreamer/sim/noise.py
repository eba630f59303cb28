"""RealSense-like depth degradation, for measuring robustness (off by default).

Noise grows with the square of depth (structured-light/stereo error), pixels at depth
discontinuities drop out, and so do dark, low-texture surfaces. Missing pixels are 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DepthNoise:
    sigma_at_1m: float = 0.002  # metres of noise at 1 m; scales with depth^2
    edge_jump_m: float = 0.03  # a neighbour farther than this marks a discontinuity
    edge_dropout: float = 0.6  # probability a discontinuity pixel is missing
    dark_luminance: float = 35.0  # 0..255
    dark_dropout: float = 0.5

    def apply(self, depth: np.ndarray, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Degrade ``depth (H, W)`` metres given the frame's ``rgb (H, W, 3)``; returns a new array."""
        valid = depth > 0
        noisy = depth + rng.standard_normal(depth.shape).astype(np.float32) * self.sigma_at_1m * depth**2
        pad = np.pad(depth, 1, mode="edge")
        jump = np.zeros(depth.shape, bool)
        for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
            jump |= np.abs(pad[dy:dy + depth.shape[0], dx:dx + depth.shape[1]] - depth) > self.edge_jump_m
        lum = rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
        drop = (jump & (rng.random(depth.shape) < self.edge_dropout)) | (
            (lum < self.dark_luminance) & (rng.random(depth.shape) < self.dark_dropout))
        return np.where(valid & ~drop, noisy, 0.0).astype(np.float32)
