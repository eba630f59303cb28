"""Checkpoints of the controlled model: a folder with ``checkpoint.json`` (preset, shapes,
training step) and ``weights.safetensors`` (DiT, prompt encoder, VAE when the preset has one).

``build(preset)`` makes a random-initialised model of a preset (tiny, small-cpu); ``load``
reads a checkpoint folder; ``save`` writes one whole (temporary folder + rename).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from r2rdreamer.completion.wan.latents import PixelCodec, WanVAECodec
from r2rdreamer.completion.wan.model import PRESETS, ControlledWan, HashedPrompt, WanPreset, build_transformer
from r2rdreamer.errors import InputError

META = "checkpoint.json"
WEIGHTS = "weights.safetensors"


@dataclass
class CompletionModel:
    """Everything inference and training need: the model, the codec, the prompt encoder."""

    preset: WanPreset
    model: ControlledWan
    codec: nn.Module
    prompt: nn.Module
    step: int = 0

    def modules(self) -> nn.ModuleDict:
        return nn.ModuleDict({"model": self.model, "codec": self.codec, "prompt": self.prompt})

    def to(self, device: str | torch.device) -> "CompletionModel":
        self.modules().to(device)
        return self


def build(preset_name: str, seed: int = 0, overrides: dict[str, Any] | None = None) -> CompletionModel:
    """A random-initialised model of a CPU preset (``overrides`` replace DiT config entries)."""
    if preset_name not in PRESETS or PRESETS[preset_name].pretrained:
        trainable = [k for k, v in PRESETS.items() if not v.pretrained]
        raise InputError(f"unknown or pretrained-only preset {preset_name!r} (random init: {', '.join(trainable)})",
                         "preset")
    preset = PRESETS[preset_name]
    if overrides:
        preset = WanPreset(**{**preset.__dict__, "transformer": {**preset.transformer, **overrides}})
    torch.manual_seed(seed)
    if preset.vae is not None:
        from diffusers import AutoencoderKLWan

        codec: nn.Module = WanVAECodec(AutoencoderKLWan(**preset.vae))
    else:
        codec = PixelCodec(preset.pixel_spatial)
    model = ControlledWan(build_transformer(preset, codec.channels), codec.channels, preset.mask_channel,
                          preset.prediction)
    prompt = HashedPrompt(int(preset.transformer["text_dim"]), preset.prompt_tokens)
    return CompletionModel(preset, model, codec, prompt)


def save(cm: CompletionModel, path: Path, extra: dict[str, Any] | None = None) -> None:
    """Write the checkpoint folder ``path`` whole (replacing an older one)."""
    from safetensors.torch import save_file

    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    state = {k: v.detach().contiguous().cpu() for k, v in cm.modules().state_dict().items()}
    save_file(state, tmp / WEIGHTS)
    meta = {"preset": cm.preset.name, "transformer": cm.preset.transformer, "prediction": cm.preset.prediction,
            "step": cm.step, **(extra or {})}
    (tmp / META).write_text(json.dumps(meta, indent=1, default=list))
    old = path.with_name(f".{path.name}.old")
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def load(path: Path) -> CompletionModel:
    """A checkpoint folder written by ``save`` (exit-2 errors name what is missing)."""
    from safetensors.torch import load_file

    path = Path(path)
    if not (path / META).is_file() or not (path / WEIGHTS).is_file():
        raise InputError(f"not a completion checkpoint (needs {META} and {WEIGHTS})", str(path))
    meta = json.loads((path / META).read_text())
    base = PRESETS.get(meta.get("preset", ""))
    if base is None:
        raise InputError(f"unknown preset {meta.get('preset')!r}", str(path / META))
    overrides = {k: tuple(v) if isinstance(v, list) and k == "patch_size" else v
                 for k, v in meta.get("transformer", {}).items() if base.transformer.get(k) != v}
    cm = build(base.name, overrides={k: v for k, v in overrides.items() if k not in ("in_channels", "out_channels")})
    if meta.get("prediction", "velocity") != cm.preset.prediction:  # checkpoints before the field: velocity
        raise InputError(f"was trained with {meta.get('prediction')} prediction; this version's {base.name} preset "
                         f"predicts {cm.preset.prediction}", str(path / META))
    missing, unexpected = cm.modules().load_state_dict(load_file(path / WEIGHTS), strict=False)
    if missing or unexpected:
        raise InputError(f"weights do not match the {base.name} preset (missing {missing[:3]}, unexpected "
                         f"{unexpected[:3]})", str(path / WEIGHTS))
    cm.step = int(meta.get("step", 0))
    return cm
