"""Video <-> latent codecs and the hole mask at latent resolution.

Videos are ``float (B, 3, T, H, W)`` in [-1, 1]. A codec maps them to latents
``(B, C, T', H', W')`` with ``T' = 1 + (T - 1) / temporal`` (the first frame alone, then
groups of ``temporal`` frames: Wan's causal VAE) and ``H' = H / spatial``:

- ``WanVAECodec``: diffusers' ``AutoencoderKLWan`` (the Wan2.1 / 2.2 VAE), latents
  normalised with the VAE's own ``latents_mean`` / ``latents_std``;
- ``PixelCodec``: space-to-depth of ``spatial x spatial`` pixel blocks, exact and weight
  free (the ``small-cpu`` preset: a random-initialised VAE means nothing at that scale).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


def video_tensor(frames: np.ndarray) -> torch.Tensor:
    """``uint8 (B, T, H, W, 3)`` (or one clip ``(T, H, W, 3)``) -> ``float (B, 3, T, H, W)`` in [-1, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(frames))
    if x.ndim == 4:
        x = x[None]
    return x.permute(0, 4, 1, 2, 3).float() / 127.5 - 1.0


def latent_frames(num_frames: int, temporal: int) -> int:
    """``T'`` of a ``T``-frame video; ``T - 1`` must be a multiple of ``temporal``."""
    if num_frames < 1 or (num_frames - 1) % temporal:
        raise ValueError(f"{num_frames} frames: a video needs 1 + {temporal} k frames")
    return 1 + (num_frames - 1) // temporal


def latent_mask(holes: torch.Tensor, temporal: int, spatial: int) -> torch.Tensor:
    """The hole mask ``q`` at latent resolution.

    Args:
        holes: ``(B, T, H, W)`` 1 = hole (unknown pixel), 0 = given by the control video.
        temporal, spatial: the codec's compression factors.

    Returns:
        ``float (B, 1, T', H', W')``: the share of hole pixels in each latent cell. Frame 0 is
        its own cell (Wan's causal first frame); frames ``1 + k*temporal .. (k+1)*temporal``
        form cell ``k + 1``; space is average-pooled over ``spatial x spatial`` blocks.
    """
    if holes.ndim != 4:
        raise ValueError(f"holes must be (B, T, H, W), got {tuple(holes.shape)}")
    b, t, h, w = holes.shape
    t_lat = latent_frames(t, temporal)
    if h % spatial or w % spatial:
        raise ValueError(f"{h}x{w} is not a multiple of the spatial factor {spatial}")
    q = holes.float()
    first = q[:, :1]
    rest = q[:, 1:].reshape(b, t_lat - 1, temporal, h, w).mean(dim=2) if t_lat > 1 else q[:, :0]
    q = torch.cat([first, rest], dim=1)  # (B, T', H, W)
    return F.avg_pool2d(q, spatial).unsqueeze(1)


class PixelCodec(nn.Module):
    """Space-to-depth "latents": each ``spatial x spatial`` RGB block becomes ``3 spatial^2``
    channels (temporal factor 1). Exact and weight free."""

    def __init__(self, spatial: int = 4) -> None:
        super().__init__()
        self.temporal, self.spatial = 1, spatial
        self.channels = 3 * spatial * spatial

    def encode(self, video: torch.Tensor) -> torch.Tensor:
        b, c, t, h, w = video.shape
        x = video.permute(0, 2, 1, 3, 4).reshape(b * t, c, h, w)
        x = F.pixel_unshuffle(x, self.spatial)
        return x.reshape(b, t, *x.shape[1:]).permute(0, 2, 1, 3, 4)

    def decode(self, latents: torch.Tensor) -> torch.Tensor:
        b, c, t, h, w = latents.shape
        x = latents.permute(0, 2, 1, 3, 4).reshape(b * t, c, h, w)
        x = F.pixel_shuffle(x, self.spatial)
        return x.reshape(b, t, *x.shape[1:]).permute(0, 2, 1, 3, 4)


class WanVAECodec(nn.Module):
    """diffusers' ``AutoencoderKLWan`` with Wan's latent normalisation (the posterior mode is
    used: training targets are deterministic given the video)."""

    def __init__(self, vae) -> None:
        super().__init__()
        self.vae = vae
        cfg = vae.config
        self.temporal = int(cfg.scale_factor_temporal or 4)
        self.spatial = int(cfg.scale_factor_spatial or 8)
        self.channels = int(cfg.z_dim)
        self.register_buffer("mean", torch.tensor(cfg.latents_mean[: self.channels]).view(1, -1, 1, 1, 1),
                             persistent=False)
        self.register_buffer("std", torch.tensor(cfg.latents_std[: self.channels]).view(1, -1, 1, 1, 1),
                             persistent=False)

    def encode(self, video: torch.Tensor) -> torch.Tensor:
        z = self.vae.encode(video.to(self.vae.dtype)).latent_dist.mode()
        return (z - self.mean.to(z)) / self.std.to(z)

    def decode(self, latents: torch.Tensor) -> torch.Tensor:
        z = latents * self.std.to(latents) + self.mean.to(latents)
        return self.vae.decode(z.to(self.vae.dtype)).sample.clamp(-1, 1)
