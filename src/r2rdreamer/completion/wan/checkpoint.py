"""Checkpoints of the controlled model: a folder with ``checkpoint.json`` (preset, shapes,
training step, LoRA settings, the pretrained base folder if any) and ``weights.safetensors``.

- CPU presets (tiny, small-cpu): the weights hold everything (DiT, prompt encoder, VAE).
- Fine-tunes of a pretrained Wan folder (``base``): the weights hold only what training
  changed (the widened patch embedding and LoRA adapters; the whole DiT when trained
  ``full``); the rest is read from the base folder, which must still be there.

``build(preset)`` makes a random-initialised model of a CPU preset; ``load`` reads a
checkpoint folder or a diffusers-format Wan folder; ``save`` writes one whole (temporary
folder + rename).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import torch
from torch import nn

from r2rdreamer.completion.wan.latents import PixelCodec, WanVAECodec
from r2rdreamer.completion.wan.model import PRESETS, CompletionModel, ControlledWan, HashedPrompt, WanPreset, build_transformer
from r2rdreamer.core.errors import InputError
from r2rdreamer.utils.device import default_dtype

META = "checkpoint.json"
WEIGHTS = "weights.safetensors"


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
    state = {k: v.detach().contiguous().cpu() for k, v in cm.modules().state_dict().items() if _saved(cm, k)}
    save_file(state, tmp / WEIGHTS)
    meta = {"preset": cm.preset.name, "transformer": cm.preset.transformer, "prediction": cm.preset.prediction,
            "step": cm.step, "trainable": cm.trainable, "lora": cm.lora,
            "base": str(cm.base) if cm.base else None,
            "trained_size": list(cm.trained_size) if cm.trained_size else None, **(extra or {})}
    (tmp / META).write_text(json.dumps(meta, indent=1, default=list))
    old = path.with_name(f".{path.name}.old")
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    shutil.rmtree(old, ignore_errors=True)


def _saved(cm: CompletionModel, key: str) -> bool:
    """Whether a state entry goes into the checkpoint (all of a CPU preset; a fine-tune's changes)."""
    if cm.base is None:
        return True
    if cm.trainable == "full":
        return key.startswith("model.")
    return "patch_embedding" in key or "lora_" in key


def check(path: Path) -> None:
    """Refuse (exit 2, naming the file) a folder ``load`` would refuse, reading only its small
    files: what ``augment`` checks before anything is written, without loading the weights."""
    from r2rdreamer.completion.wan.pretrained import is_pretrained_dir

    path = Path(path)
    if is_pretrained_dir(path):
        return
    if not (path / META).is_file() or not (path / WEIGHTS).is_file():
        raise InputError(f"not a completion checkpoint (needs {META} and {WEIGHTS}) nor a diffusers-format Wan "
                         f"folder (transformer/, vae/, text_encoder/, tokenizer/)", str(path))
    try:
        meta = json.loads((path / META).read_text())
    except json.JSONDecodeError as err:
        raise InputError(f"is not valid JSON ({err.msg}, line {err.lineno})", str(path / META)) from None
    if meta.get("base"):
        if not is_pretrained_dir(Path(meta["base"])):
            raise InputError(f"this fine-tune's pretrained base {meta['base']} is not there (move it back or edit "
                             f"'base')", str(path / META))
    elif meta.get("preset", "") not in PRESETS:
        raise InputError(f"unknown preset {meta.get('preset')!r}", str(path / META))
    _trained_size(meta, path)


def load(path: Path, device: str = "cpu") -> CompletionModel:
    """A checkpoint folder written by ``save``, or a diffusers-format Wan folder (its DiT with a
    zero-initialised control branch); exit-2 errors name what is missing."""
    from safetensors.torch import load_file

    from r2rdreamer.completion.wan.pretrained import is_pretrained_dir, load_pretrained

    path = Path(path)
    check(path)  # the folder's small files, before any weight is read
    if is_pretrained_dir(path):
        return load_pretrained(path, default_dtype(device))
    meta = json.loads((path / META).read_text())
    if meta.get("base"):
        cm = load_pretrained(Path(meta["base"]), default_dtype(device))
        where = str(path / META)
    else:
        cm, where = _build_from_meta(meta, path), ""
    if meta.get("lora"):
        from r2rdreamer.completion.wan.lora import add_lora

        cm.lora = add_lora(cm.model.transformer, meta["lora"]["rank"], meta["lora"]["alpha"], meta["lora"]["targets"])
    missing, unexpected = cm.modules().load_state_dict(load_file(path / WEIGHTS), strict=False)
    if unexpected or (missing and not cm.base):
        raise InputError(f"weights do not match the {cm.preset.name} preset{' of ' + where if where else ''} "
                         f"(missing {missing[:3]}, unexpected {unexpected[:3]})", str(path / WEIGHTS))
    cm.step, cm.trainable = int(meta.get("step", 0)), meta.get("trainable", "full")
    cm.trained_size = _trained_size(meta, path)  # check() has refused a bad one
    return cm


def _trained_size(meta: dict[str, Any], path: Path) -> tuple[int, int] | None:
    """``checkpoint.json``'s ``trained_size`` ``[width, height]`` (px), or None where the
    checkpoint predates the field."""
    size = meta.get("trained_size")
    if size is None:
        return None
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and v > 0 for v in size)):
        raise InputError(f"trained_size must be [width, height] in positive pixels, got {size!r}", str(path / META))
    return int(size[0]), int(size[1])


def _build_from_meta(meta: dict[str, Any], path: Path) -> CompletionModel:
    base = PRESETS.get(meta.get("preset", ""))
    if base is None:
        raise InputError(f"unknown preset {meta.get('preset')!r}", str(path / META))
    overrides = {k: tuple(v) if isinstance(v, list) and k == "patch_size" else v
                 for k, v in meta.get("transformer", {}).items() if base.transformer.get(k) != v}
    cm = build(base.name, overrides={k: v for k, v in overrides.items() if k not in ("in_channels", "out_channels")})
    if meta.get("prediction", "velocity") != cm.preset.prediction:  # checkpoints before the field: velocity
        raise InputError(f"was trained with {meta.get('prediction')} prediction; this version's {base.name} preset "
                         f"predicts {cm.preset.prediction}", str(path / META))
    return cm
