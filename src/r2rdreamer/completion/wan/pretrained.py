"""Pretrained Wan weights from a local diffusers-format folder (the ``wan2.2-ti2v-5b`` preset).

The folder is what ``Wan-AI/Wan2.2-TI2V-5B-Diffusers`` holds (or any Wan text-to-video /
TI2V checkpoint in that layout)::

    transformer/   WanTransformer3DModel   (in_channels = the VAE's z_dim: 48 for TI2V-5B)
    vae/           AutoencoderKLWan        (Wan2.2: 4x16x16, 48 channels)
    text_encoder/  UMT5EncoderModel
    tokenizer/     its tokenizer

The DiT's patch embedding is widened for the control branch (control latent + hole mask,
zero-initialised: the loaded model equals the pretrained one until it is fine-tuned); the text
encoder is frozen and encodes prompts as Wan's pipelines do (padded to ``max_tokens``, the
embeddings past each prompt's length set to zero).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch
from torch import nn

from r2rdreamer.completion.wan.latents import WanVAECodec
from r2rdreamer.completion.wan.model import PRESETS, CompletionModel, ControlledWan, expand_patch_embedding
from r2rdreamer.core.errors import InputError

PARTS = ("transformer", "vae", "text_encoder", "tokenizer")
DEFAULT_PRESET = "wan2.2-ti2v-5b"


def is_pretrained_dir(path: Path) -> bool:
    """True when ``path`` looks like a diffusers-format Wan folder (``transformer/config.json``)."""
    return (Path(path) / "transformer" / "config.json").is_file()


class UMT5Prompt(nn.Module):
    """Wan's text condition: a frozen UMT5 encoder, ``(B, max_tokens, d_model)``."""

    trainable = False

    def __init__(self, encoder: nn.Module, tokenizer, max_tokens: int = 226) -> None:
        super().__init__()
        self.encoder, self.tokenizer, self.max_tokens = encoder, tokenizer, max_tokens
        self.encoder.requires_grad_(False)

    @torch.no_grad()
    def forward(self, prompts: list[str]) -> torch.Tensor:
        tokens = self.tokenizer([" ".join(p.split()) for p in prompts], padding="max_length",
                                max_length=self.max_tokens, truncation=True, add_special_tokens=True,
                                return_attention_mask=True, return_tensors="pt")
        device = next(self.encoder.parameters()).device
        ids, mask = tokens.input_ids.to(device), tokens.attention_mask.to(device)
        hidden = self.encoder(ids, mask).last_hidden_state
        return hidden * mask[..., None].to(hidden)


def _require_parts(path: Path) -> None:
    if not path.is_dir():
        raise InputError("pretrained model folder not found", str(path))
    missing = [p for p in PARTS if not (path / p).is_dir()]
    if missing:
        raise InputError(f"not a diffusers-format Wan folder: missing {', '.join(f'{m}/' for m in missing)} "
                         f"(expected {', '.join(PARTS)})", str(path))


def load_pretrained(path: Path, dtype: torch.dtype | None = None, max_tokens: int = 226,
                    preset_name: str = DEFAULT_PRESET):
    """A ``CompletionModel`` from a local diffusers-format Wan folder.

    Args:
        path: the folder (see the module docstring).
        dtype: the DiT's and text encoder's dtype (default float32; ``checkpoint.load`` passes bf16
            for a CUDA device, ``utils.device.default_dtype``);
            the VAE stays float32 as Wan's pipelines keep it.
        max_tokens: the prompt length the text encoder pads to.
    """
    from diffusers import AutoencoderKLWan, WanTransformer3DModel
    from transformers import AutoTokenizer, UMT5EncoderModel


    path = Path(path).resolve()
    _require_parts(path)
    if dtype is None:
        dtype = torch.float32
    vae = AutoencoderKLWan.from_pretrained(path / "vae", torch_dtype=torch.float32)
    codec = WanVAECodec(vae)
    transformer = WanTransformer3DModel.from_pretrained(path / "transformer", torch_dtype=dtype)
    c = codec.channels
    if transformer.config.in_channels != c or transformer.config.out_channels != c:
        raise InputError(f"the DiT takes {transformer.config.in_channels} channels and the VAE makes {c}: only "
                         f"text-to-video / TI2V checkpoints (in_channels = z_dim) can take the control branch",
                         str(path / "transformer" / "config.json"))
    expand_patch_embedding(transformer, 2 * c + 1)
    model = ControlledWan(transformer, c, mask_channel=True, prediction="velocity")
    encoder = UMT5EncoderModel.from_pretrained(path / "text_encoder", torch_dtype=dtype)
    tokenizer = AutoTokenizer.from_pretrained(path / "tokenizer")
    if encoder.config.d_model != transformer.config.text_dim:
        raise InputError(f"the text encoder's width {encoder.config.d_model} is not the DiT's text_dim "
                         f"{transformer.config.text_dim}", str(path / "text_encoder"))
    config = {k: v for k, v in transformer.config.items() if not k.startswith("_")}
    preset = dataclasses.replace(PRESETS[preset_name], transformer=config)
    return CompletionModel(preset, model, codec, UMT5Prompt(encoder, tokenizer, max_tokens), base=path)
