"""The lerobot policy a preset trains, built from a dataset's features: the model, its
pre/post-processors (normalised with the training data's statistics) and its optimiser.

- Diffusion Policy (``cpu``, ``standard``): ``DiffusionConfig`` with a random crop of ``CROP``
  of the image, AdamW at 1e-4 (Diffusion Policy's betas 0.95 / 0.999), gradients clipped at 10.
- pi0 (``pi0``): ``PI0Config`` (``r2rdreamer.policy.pi0``), optionally from a pretrained
  checkpoint, with pi0's own optimiser settings (AdamW 2.5e-5, betas 0.9 / 0.95, clip 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from r2rdreamer.core.errors import InputError
from r2rdreamer.core.mapping import typed_settings
from r2rdreamer.policy.config import CROP, POLICY_TYPES, PRESETS, PolicyTrainConfig
from r2rdreamer.policy.encoder import cut_policy, encoders, load_diffusion
from r2rdreamer.policy.encoder_weights import load_encoder_weights


@dataclass
class BuiltPolicy:
    policy: Any
    pre: Any
    post: Any
    optimizer: torch.optim.Optimizer
    clip_norm: float


def diffusion_config(inputs, outputs, image_hw: tuple[int, int], config: PolicyTrainConfig, device: str):
    """lerobot's ``DiffusionConfig`` for the preset, with a crop of ``CROP`` of the image (of the
    image resized to ``config.image_resize`` when given: the encoder's own ``resize_shape``)."""
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    h, w = image_hw
    if config.image_resize is None:
        view = {"crop_shape": (int(h * CROP) // 4 * 4, int(w * CROP) // 4 * 4)}
    else:  # the encoder resizes first, then crops CROP of the resized image (lerobot derives the crop)
        view = {"resize_shape": tuple(config.image_resize), "crop_ratio": CROP, "crop_shape": None}
    settings = {**PRESETS[config.preset], **view, **typed_settings(DiffusionConfig, config.overrides or {}, "overrides")}
    try:
        cfg = DiffusionConfig(input_features=inputs, output_features=outputs, device=device, **settings)
    except (TypeError, ValueError) as err:
        raise InputError(f"bad Diffusion Policy setting: {err}", "overrides") from None
    if cfg.env_state_feature is not None:  # lerobot leaves an environment state unnormalised by default
        from lerobot.configs.types import NormalizationMode

        cfg.normalization_mapping = {**cfg.normalization_mapping, "ENV": NormalizationMode.MIN_MAX}
    return cfg


def build_policy(config: PolicyTrainConfig, inputs, outputs, image_hw: tuple[int, int], stats: dict,
                 device: str) -> BuiltPolicy:
    """A fresh (or ``config.pretrained``) policy in training mode on ``device``, its image encoder
    from ``config.encoder_weights`` when given (and kept fixed with ``config.encoder_frozen``); the
    seed is set first."""
    torch.manual_seed(config.seed)
    if POLICY_TYPES[config.preset] == "pi0":
        return _build_pi0(config, inputs, outputs, stats, device)
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
    from lerobot.policies.factory import make_pre_post_processors

    cfg = diffusion_config(inputs, outputs, image_hw, config, device)
    policy = _load(DiffusionPolicy, cfg, config.pretrained, load=load_diffusion)  # rebuilds a saved cut
    try:
        cut_policy(policy, config.encoder_stages)
    except ValueError as err:  # a pretrained encoder already cut shorter
        raise InputError(str(err), "encoder_stages") from None
    if config.encoder_weights is not None:
        try:
            load_encoder_weights(policy, config.encoder_weights)
        except ValueError as err:
            raise InputError(str(err), "encoder_weights") from None
    if config.encoder_frozen:
        for encoder in encoders(policy):
            encoder.requires_grad_(False)
    policy = policy.to(device).train()
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    with_crop(pre, inputs, config.image_crop)
    opt = adamw([p for p in policy.parameters() if p.requires_grad], lr=config.lr or 1e-4, betas=(0.95, 0.999),
                weight_decay=1e-6)
    return BuiltPolicy(policy, pre, post, opt, 10.0)


def with_crop(pre, inputs, crop: tuple[int, int, int, int] | None) -> None:
    """Put lerobot's ``ImageCropResizeProcessorStep`` for ``crop`` (top, left, height, width) on
    every camera of ``inputs`` first in the preprocessor ``pre`` (in place; None: nothing). Saved
    with the pipeline, it crops wherever the run is loaded."""
    if crop is None:
        return
    from lerobot.configs.types import FeatureType
    from lerobot.processor import ImageCropResizeProcessorStep

    cameras = {k: tuple(crop) for k, f in inputs.items() if f.type is FeatureType.VISUAL}
    pre.steps = [ImageCropResizeProcessorStep(crop_params_dict=cameras), *pre.steps]


def adamw(params, **settings) -> torch.optim.AdamW:
    """AdamW with PyTorch's fused kernel, which also runs on CPU: for Diffusion Policy's ResNet-18
    it makes the optimiser step about 7 times faster on one CPU thread than the per-tensor loop
    PyTorch picks for CPU parameters (``benchmarks/adamw_step.py``). The same update, up to
    floating-point rounding."""
    params = list(params)
    fused = all(p.is_floating_point() for p in params)  # the kernel's dtypes; CPU, CUDA and MPS all take it
    return torch.optim.AdamW(params, fused=fused or None, **settings)


def _build_pi0(config: PolicyTrainConfig, inputs, outputs, stats: dict, device: str) -> BuiltPolicy:
    from lerobot.policies.pi0.modeling_pi0 import PI0Policy

    from r2rdreamer.policy.pi0 import pi0_config, pi0_processors

    cfg = pi0_config(inputs, outputs, device, {**PRESETS["pi0"], **(config.overrides or {})})
    pre, post = pi0_processors(cfg, stats, config.tokenizer)
    with_crop(pre, inputs, config.image_crop)
    policy = _load(PI0Policy, cfg, config.pretrained).to(device).train()
    preset = cfg.get_optimizer_preset()
    if config.lr:
        preset.lr = config.lr
    params = [p for p in policy.parameters() if p.requires_grad]
    return BuiltPolicy(policy, pre, post, preset.build(params), preset.grad_clip_norm)


# how torch's strict ``load_state_dict`` opens its report of shapes or names other than the model's
STATE_DICT_ERROR = "Error(s) in loading state_dict"


def _load(cls, cfg, pretrained: str | None, load=None):
    """A fresh ``cls(cfg)``, or the ``pretrained`` checkpoint through ``load`` (default: lerobot's
    ``from_pretrained``) with ``cfg`` as its config."""
    if pretrained is None:
        return cls(cfg)
    path = Path(pretrained)
    if not (path / "config.json").is_file() or not (path / "model.safetensors").is_file():
        raise InputError("not a lerobot policy checkpoint (config.json, model.safetensors)", str(path))
    try:
        return (load or cls.from_pretrained)(path, config=cfg)
    except RuntimeError as err:
        if not str(err).startswith(STATE_DICT_ERROR):  # not a mismatch (e.g. out of memory): as it is
            raise
        raise InputError(f"checkpoint does not fit this config: {_first_mismatch(str(err))}", str(path)) from None


def _first_mismatch(message: str) -> str:
    """The first of the problems torch's ``load_state_dict`` lists in ``message``, and how many more."""
    lines = [line.strip() for line in message.splitlines()[1:] if line.strip()] or [message.strip()]
    more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
    return lines[0].rstrip(".") + more


def delta_timestamps(cfg, inputs, fps: float) -> dict[str, list[float]]:
    """The frames (seconds from the current one) each training sample reads, per feature."""
    out = {}
    if cfg.observation_delta_indices is not None:
        out.update({k: [i / fps for i in cfg.observation_delta_indices] for k in inputs})
    out["action"] = [i / fps for i in cfg.action_delta_indices]
    return out
