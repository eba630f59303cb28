"""The projection-controlled video model: Wan's DiT over channel-concatenated tokens of the
noisy video latent, the control-video latent and (optionally) the hole mask.

Time convention. The paper writes ``x_tau = (1 - tau) x_0 + tau x_1`` (``x_0`` noise,
``x_1`` data, ``tau = 1`` clean) and a velocity ``x_1 - x_0``. Wan (and diffusers' flow-match
scheduler) runs the other way: timestep ``1000 sigma`` with ``sigma = 1 - tau`` and a predicted
velocity ``noise - data``. ``ControlledWan.velocity`` converts, so a pretrained Wan DiT is used
in its own convention and the loss is the paper's.

Reference image (Wan2.2 TI2V). Given a reference latent frame, it replaces latent frame 0 and
those tokens get timestep 0 (clean), as TI2V-5B conditions on its input image.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn


@dataclass(frozen=True)
class WanPreset:
    """A model size: the DiT's config, the codec, and the prompt encoder's size.

    Attributes:
        transformer: ``WanTransformer3DModel`` keyword arguments (``in_channels`` is set
            from the codec: latent + control latent + mask channel).
        vae: ``AutoencoderKLWan`` keyword arguments, or None for the pixel codec.
        pixel_spatial: the pixel codec's block size (``vae`` None).
        mask_channel: feed the latent-resolution hole mask as one more input channel.
        prompt_tokens: the hashed prompt encoder's sequence length (tiny / small presets).
        frames, size: the training clip (frames ``1 + 4k``; ``(width, height)`` px).
        prediction: what the DiT outputs: ``velocity`` (Wan's own ``noise - data``: the
            pretrained presets) or ``data`` (the clean latent, turned into the velocity
            ``(x_hat - x_tau) / (1 - tau)``). A pixel-space DiT narrower than its patches
            (``small-cpu``: 128 wide, 192 values per token) cannot output full-rank noise, so
            velocity prediction leaves noise in every frame; data prediction does not.
    """

    name: str
    transformer: dict[str, Any]
    vae: dict[str, Any] | None = None
    pixel_spatial: int = 4
    mask_channel: bool = True
    prompt_tokens: int = 16
    frames: int = 9
    size: tuple[int, int] = (32, 32)
    pretrained: bool = False
    prediction: str = "velocity"
    notes: str = ""


PRESETS: dict[str, WanPreset] = {
    "tiny": WanPreset(
        "tiny",
        transformer=dict(patch_size=(1, 2, 2), num_attention_heads=2, attention_head_dim=12, out_channels=16,
                         text_dim=32, freq_dim=256, ffn_dim=32, num_layers=2, cross_attn_norm=True,
                         qk_norm="rms_norm_across_heads", rope_max_seq_len=32),
        vae=dict(base_dim=3, z_dim=16, dim_mult=[1, 1, 1, 1], num_res_blocks=1, temperal_downsample=[False, True, True]),
        frames=9, size=(32, 32), notes="random init, CPU tests"),
    "small-cpu": WanPreset(
        "small-cpu",
        transformer=dict(patch_size=(1, 2, 2), num_attention_heads=4, attention_head_dim=32, out_channels=48,
                         text_dim=64, freq_dim=256, ffn_dim=512, num_layers=4, cross_attn_norm=True,
                         qk_norm="rms_norm_across_heads", rope_max_seq_len=256),
        vae=None, pixel_spatial=4, frames=17, size=(64, 48), prediction="data",
        notes="pixel-space codec (4x4 space-to-depth), trainable on a CPU at low resolution"),
    "wan2.2-ti2v-5b": WanPreset(
        "wan2.2-ti2v-5b", transformer={}, vae=None, frames=121, size=(1280, 704), pretrained=True,
        notes="Wan2.2-TI2V-5B in diffusers format from a local folder (transformer/, vae/, text_encoder/, "
              "tokenizer/: pretrained.load_pretrained); GPU"),
}


def expand_patch_embedding(transformer: nn.Module, in_channels: int) -> nn.Module:
    """Widen the DiT's input ``Conv3d`` to ``in_channels``: the old weights go to the first
    channels, the new ones start at zero, so the expanded model's output equals the original
    one whatever the new channels hold (at step 0 of fine-tuning)."""
    old = transformer.patch_embedding
    if in_channels < old.in_channels:
        raise ValueError(f"cannot shrink the patch embedding from {old.in_channels} to {in_channels} channels")
    new = nn.Conv3d(in_channels, old.out_channels, kernel_size=old.kernel_size, stride=old.stride,
                    device=old.weight.device, dtype=old.weight.dtype)
    with torch.no_grad():
        new.weight.zero_()
        new.weight[:, : old.in_channels] = old.weight
        new.bias.copy_(old.bias)
    transformer.patch_embedding = new
    transformer.register_to_config(in_channels=in_channels)
    return transformer


class HashedPrompt(nn.Module):
    """A small learned prompt encoder for the tiny / small presets: words hashed (CRC32) into
    an embedding table, ``(B, tokens, dim)`` with a learned padding row. The 5B preset uses
    Wan's UMT5 instead."""

    def __init__(self, dim: int, tokens: int = 16, vocab: int = 4096) -> None:
        super().__init__()
        self.tokens, self.vocab = tokens, vocab
        self.embed = nn.Embedding(vocab + 1, dim)  # row ``vocab`` = padding

    def ids(self, prompts: list[str]) -> torch.Tensor:
        rows = []
        for p in prompts:
            words = [zlib.crc32(w.encode()) % self.vocab for w in p.lower().split()][: self.tokens]
            rows.append(words + [self.vocab] * (self.tokens - len(words)))
        return torch.tensor(rows, dtype=torch.long, device=self.embed.weight.device)

    def forward(self, prompts: list[str]) -> torch.Tensor:
        return self.embed(self.ids(prompts))


MIN_SIGMA = 0.05  # the data-prediction velocity's denominator floor


class ControlledWan(nn.Module):
    """Wan's DiT with the dense control branch.

    Args:
        transformer: a ``WanTransformer3DModel`` whose ``in_channels`` is ``2 C (+1)`` for
            latent channels ``C`` (see ``expand_patch_embedding`` for a pretrained one).
        latent_channels: ``C``; mask_channel: the hole mask is one more input channel.
    """

    def __init__(self, transformer: nn.Module, latent_channels: int, mask_channel: bool = True,
                 prediction: str = "velocity") -> None:
        super().__init__()
        expected = 2 * latent_channels + int(mask_channel)
        if transformer.config.in_channels != expected:
            raise ValueError(f"the DiT takes {transformer.config.in_channels} channels, the control branch needs "
                             f"{expected}")
        if prediction not in ("velocity", "data"):
            raise ValueError(f"prediction must be 'velocity' or 'data', got {prediction!r}")
        self.transformer, self.latent_channels, self.mask_channel = transformer, latent_channels, mask_channel
        self.prediction = prediction

    def velocity(self, x_tau: torch.Tensor, control: torch.Tensor, q: torch.Tensor | None, tau: torch.Tensor,
                 text: torch.Tensor, reference: torch.Tensor | None = None) -> torch.Tensor:
        """``v_theta([x_tau; c], tau, l, r)`` in the paper's convention (``x_1 - x_0``).

        Args:
            x_tau, control: ``(B, C, T', H', W')`` latents; q: ``(B, 1, T', H', W')`` hole share.
            tau: ``(B,)`` in [0, 1] (1 = clean); text: ``(B, L, text_dim)``.
            reference: ``(B, C, 1, H', W')`` clean latent of frame 0, or None.
        """
        x = x_tau
        if reference is not None:
            x = torch.cat([reference.to(x), x[:, :, 1:]], dim=2)
        parts = [x, control.to(x)]
        if self.mask_channel:
            if q is None:
                raise ValueError("this model takes the hole mask as input")
            parts.append(q.to(x))
        b, _, t, h, w = x.shape
        sigma_t = (1.0 - tau).to(x) * 1000.0
        p_t, p_h, p_w = self.transformer.config.patch_size
        per_frame = (h // p_h) * (w // p_w)
        timestep = sigma_t[:, None].expand(b, (t // p_t) * per_frame).clone()
        if reference is not None:  # TI2V: the reference frame's tokens are clean
            timestep[:, :per_frame] = 0.0
        compute = self.transformer.proj_out.weight.dtype  # bf16 for a pretrained DiT on CUDA
        with torch.autocast(x.device.type, dtype=compute, enabled=compute != torch.float32):
            u = self.transformer(torch.cat(parts, dim=1), timestep=timestep, encoder_hidden_states=text.to(x),
                                 return_dict=False)[0].to(x.dtype)
        if self.prediction == "data":  # u = x_hat_1; clamped as tau -> 1
            return (u - x) / (1.0 - tau.to(x)).clamp_min(MIN_SIGMA).view(-1, 1, 1, 1, 1)
        return -u  # Wan predicts noise - data


def build_transformer(preset: WanPreset, latent_channels: int):
    """A random-initialised DiT of ``preset`` for ``latent_channels``-channel latents."""
    from diffusers import WanTransformer3DModel

    cfg = dict(preset.transformer)
    cfg["in_channels"] = 2 * latent_channels + int(preset.mask_channel)
    cfg["out_channels"] = latent_channels
    return WanTransformer3DModel(**cfg)


@dataclass
class CompletionModel:
    """Everything inference and training need: the model, the codec, the prompt encoder."""

    preset: WanPreset
    model: ControlledWan
    codec: nn.Module
    prompt: nn.Module
    step: int = 0
    base: Path | None = None  # the pretrained folder this model was loaded from
    lora: dict[str, Any] | None = None  # ``lora.add_lora``'s settings when adapters are in
    trainable: str = "full"  # what training changes: full | control | lora
    trained_size: tuple[int, int] | None = None  # (width, height) px of the frames it was trained on

    def modules(self) -> nn.ModuleDict:
        return nn.ModuleDict({"model": self.model, "codec": self.codec, "prompt": self.prompt})

    def to(self, device: str | torch.device) -> "CompletionModel":
        self.modules().to(device)
        return self
