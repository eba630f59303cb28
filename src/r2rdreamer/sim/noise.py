"""RealSense-like depth degradation, for measuring robustness (off by default).

Noise grows with the square of depth (structured-light/stereo error), pixels at depth
discontinuities drop out, and so do dark, low-texture surfaces. Missing pixels are 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np


@dataclass(frozen=True)
class DepthNoise:
    sigma_at_1m: float = 0.002  # metres of noise at 1 m; scales with depth^2
    edge_jump_m: float = 0.03  # a neighbour farther than this marks a discontinuity
    edge_dropout: float = 0.6  # probability a discontinuity pixel is missing
    dark_luminance: float = 35.0  # 0..255
    dark_dropout: float = 0.5

    @classmethod
    def of_strength(cls, strength: float) -> "DepthNoise":
        """The default noise with its sigma and drop-out probabilities times ``strength``
        (``sim record --noise STRENGTH``; 1 is a RealSense D435 at arm's length)."""
        if strength < 0:
            raise ValueError(f"noise strength must be >= 0, got {strength}")
        d = cls()
        return replace(d, sigma_at_1m=d.sigma_at_1m * strength, edge_dropout=min(1.0, d.edge_dropout * strength),
                       dark_dropout=min(1.0, d.dark_dropout * strength))

    def to_dict(self) -> dict:
        return asdict(self)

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


@dataclass(frozen=True)
class CalibrationError:
    """A hand-eye calibration that is off: the dataset states ``T_world_cam`` moved by
    ``translation_m`` (metres, a random direction) and turned by ``rotation_deg`` (degrees, about
    a random axis through the camera centre) from the true pose the frames are rendered from,
    and states a focal length ``focal_pct`` percent off (a random sign; 0: the true ``K``).
    Drawn once per camera from a seed, as a rig is calibrated once."""

    translation_m: float = 0.02
    rotation_deg: float = 2.0
    focal_pct: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)

    def stated_K(self, K: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The stated ``(3, 3)`` intrinsics of a camera whose true ones are ``K``."""
        out = np.array(K, dtype=np.float64)
        if self.focal_pct == 0:  # no draw: the poses drawn after it stay those of a pose-only error
            return out
        out[[0, 1], [0, 1]] *= 1.0 + np.sign(rng.uniform(-1, 1)) * self.focal_pct / 100.0
        return out

    def stated(self, T_world_cam: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The stated ``(4, 4)`` pose of a camera whose true pose is ``T_world_cam``."""
        from scipy.spatial.transform import Rotation

        axis, direction = rng.standard_normal(3), rng.standard_normal(3)
        axis, direction = axis / np.linalg.norm(axis), direction / np.linalg.norm(direction)
        out = np.array(T_world_cam, dtype=np.float64)
        out[:3, :3] = Rotation.from_rotvec(np.deg2rad(self.rotation_deg) * axis).as_matrix() @ out[:3, :3]
        out[:3, 3] = out[:3, 3] + self.translation_m * direction
        return out
