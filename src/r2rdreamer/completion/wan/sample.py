"""Chunked inference of the controlled Wan model over a long control video.

A video of any length is cut into chunks of ``F = 1 + temporal k`` frames that overlap by one
frame: chunk ``i`` covers frames ``i (F - 1) .. i (F - 1) + F - 1``. The first chunk is
conditioned on text and control only; each later chunk also on the last generated frame of
the previous chunk as its reference image (its latent frame 0, clean). The last chunk is
padded with copies of its last control frame (all holes) and cropped; frames are padded to a
multiple of the latent grid (black, holes) and cropped back. Each chunk's colours are matched
to the first chunk's statistics (per channel mean / std over the generated pixels), the drift
users of chunked Wan generation see. The caller composes with the control video
(``completion.base.compose``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from itertools import islice

import numpy as np
import torch

from r2rdreamer.completion.wan.latents import latent_mask, video_tensor


@dataclass(frozen=True)
class SamplerConfig:
    """Attributes:
        steps: Euler steps from noise (tau = 0) to data (tau = 1), taken by diffusers'
            ``FlowMatchEulerDiscreteScheduler`` (``make_scheduler``).
        shift: Wan's timestep shift (sigma' = shift sigma / (1 + (shift - 1) sigma)); 1 = uniform.
        color_match: match each chunk's colour statistics to the first chunk's.
        seed: the noise seed (chunk ``i`` draws from ``(seed, i)``).
    """

    steps: int = 20
    shift: float = 1.0
    color_match: bool = True
    seed: int = 0


def make_scheduler(steps: int, shift: float):
    """diffusers' ``FlowMatchEulerDiscreteScheduler`` (Wan's sampler) on ``steps`` uniform sigmas
    from 1 to 0, shifted by Wan's ``sigma' = shift sigma / (1 + (shift - 1) sigma)``. Its sigma is
    our ``1 - tau`` and its model output the velocity ``d x / d sigma``, i.e. ``-v`` for our
    ``v = d x / d tau``."""
    from diffusers import FlowMatchEulerDiscreteScheduler

    scheduler = FlowMatchEulerDiscreteScheduler(num_train_timesteps=1000, shift=shift)
    scheduler.set_timesteps(sigmas=np.linspace(1.0, 0.0, steps + 1)[:-1].tolist())
    return scheduler


def match_colors(frames: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``uint8 (T, H, W, 3)`` frames with their per-channel mean / std moved to ``mean (3,)``,
    ``std (3,)``."""
    x = frames.astype(np.float64)
    m, s = x.reshape(-1, 3).mean(axis=0), x.reshape(-1, 3).std(axis=0) + 1e-6
    return np.clip(np.rint((x - m) / s * std + mean), 0, 255).astype(np.uint8)


def _to_frames(video: torch.Tensor) -> np.ndarray:
    return ((video[0].permute(1, 2, 3, 0).clamp(-1, 1) + 1.0) * 127.5).round().to(torch.uint8).cpu().numpy()


class ChunkedSampler:
    """Generate RGB for a control video with a ``ControlledWan`` and a codec.

    Args:
        model: ``ControlledWan``; codec: ``PixelCodec`` / ``WanVAECodec``; text: ``(1, L, D)``
            prompt embedding; chunk: frames per chunk (``1 + temporal k``).
    """

    def __init__(self, model, codec, text: torch.Tensor, chunk: int, config: SamplerConfig = SamplerConfig()) -> None:
        if (chunk - 1) % codec.temporal:
            raise ValueError(f"chunk of {chunk} frames: needs 1 + {codec.temporal} k")
        self.model, self.codec, self.text, self.chunk, self.config = model, codec, text, chunk, config
        patch = model.transformer.config.patch_size
        self.grid = codec.spatial * int(patch[1]), codec.spatial * int(patch[2])

    def _pad(self, control: np.ndarray, holes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t, h, w = holes.shape
        gh, gw = self.grid
        H, W = -(-h // gh) * gh, -(-w // gw) * gw
        pad_t = self.chunk - t
        c = np.zeros((self.chunk, H, W, 3), np.uint8)
        q = np.ones((self.chunk, H, W), bool)
        c[:t, :h, :w], q[:t, :h, :w] = control, holes
        if pad_t > 0:  # the last control frame again, all holes
            c[t:, :h, :w] = control[-1]
        return c, q

    @torch.no_grad()
    def generate_chunk(self, control: np.ndarray, holes: np.ndarray, reference: np.ndarray | None,
                       index: int) -> np.ndarray:
        """``uint8 (t, H, W, 3)`` for ``t <= chunk`` control frames ``(t, H, W, 3)`` and hole masks
        ``(t, H, W)``; ``reference`` ``(H, W, 3)`` is frame 0 as already generated, or None."""
        t, h, w = holes.shape
        c, q = self._pad(control, holes)
        device = next(self.model.parameters()).device
        c_lat = self.codec.encode(video_tensor(c).to(device))
        q_lat = latent_mask(torch.from_numpy(q)[None].to(device), self.codec.temporal, self.codec.spatial)
        ref = None
        if reference is not None:
            r = np.zeros_like(c[:1])
            r[0, :h, :w] = reference
            ref = self.codec.encode(video_tensor(r).to(device))
        g = torch.Generator(device="cpu").manual_seed(int(np.random.SeedSequence([self.config.seed, index])
                                                          .generate_state(1)[0]))
        x = torch.randn(c_lat.shape, generator=g).to(c_lat)
        scheduler = make_scheduler(self.config.steps, self.config.shift)
        for k, timestep in enumerate(scheduler.timesteps):
            tau = (1.0 - scheduler.sigmas[k]).to(device=device, dtype=x.dtype).expand(1)
            v = self.model.velocity(x, c_lat, q_lat, tau, self.text.to(device), ref)
            x = scheduler.step(-v, timestep, x).prev_sample
        if ref is not None:
            x = torch.cat([ref, x[:, :, 1:]], dim=2)
        return _to_frames(self.codec.decode(x))[:t, :h, :w]

    def __call__(self, frames: Iterable[tuple[np.ndarray, np.ndarray]]) -> Iterator[np.ndarray]:
        """Yield one generated ``uint8 (H, W, 3)`` frame per ``(control (H, W, 3), holes (H, W))``
        pair, in order, holding one chunk at a time."""
        it = iter(frames)
        window = list(islice(it, self.chunk))
        stats, previous, i = None, None, 0
        while window:
            out = self.generate_chunk(np.stack([c for c, _ in window]), np.stack([h for _, h in window]), previous, i)
            if self.config.color_match:
                if stats is None:
                    flat = out.reshape(-1, 3).astype(np.float64)
                    stats = flat.mean(axis=0), flat.std(axis=0)
                else:
                    out = match_colors(out, *stats)
            yield from out if i == 0 else out[1:]  # a later chunk's frame 0 is the previous chunk's last
            more = list(islice(it, self.chunk - 1)) if len(window) == self.chunk else []
            if not more:
                return
            window, previous, i = [window[-1]] + more, out[-1], i + 1
