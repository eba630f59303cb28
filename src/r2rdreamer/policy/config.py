"""Policy training settings (``r2rdreamer policy train``) and the Diffusion Policy presets.

- ``cpu``: what this 2-core machine trains in about a second per step at batch 8 at 96x96
  (a ResNet-18 trained from scratch with group norm, a UNet of ``down_dims`` 64-128-256, DDIM with
  10 inference steps). Smaller than Diffusion Policy's published setting: expect a weaker policy.
- ``standard``: lerobot's Diffusion Policy defaults (UNet 512-1024-2048, DDPM 100 steps), for a GPU.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

PRESETS: dict[str, dict[str, Any]] = {
    "cpu": dict(n_obs_steps=2, horizon=16, n_action_steps=8, down_dims=(64, 128, 256), num_inference_steps=10,
                noise_scheduler_type="DDIM", vision_backbone="resnet18", pretrained_backbone_weights=None,
                use_group_norm=True),
    "standard": dict(n_obs_steps=2, horizon=16, n_action_steps=8, pretrained_backbone_weights=None,
                     use_group_norm=True),
}
CROP = 0.9  # random crop share of the image in training (centre crop at inference), as Diffusion Policy does


@dataclass(frozen=True)
class PolicyTrainConfig:
    """Attributes:
        preset: ``cpu`` or ``standard`` (``PRESETS``); overrides: ``DiffusionConfig`` fields.
        steps, minutes: the step budget and an optional wall-clock budget (stops early).
        batch, lr, seed: the optimiser's batch, learning rate and every random draw's seed.
        camera: the camera feature to train on (default: the dataset's first camera).
        device: ``auto`` (CUDA when present), ``cpu`` or ``cuda``; save_every: checkpoint period.
        rotation: the rotation encoding the policy learns for end-effector actions (``rot6d``,
            continuous; ``axis_angle`` / ``quat_xyzw`` are the alternatives; ``None`` keeps the
            dataset's), see ``r2rdreamer.policy.actions``.
    """

    preset: str = "cpu"
    overrides: dict[str, Any] | None = None
    steps: int = 5000
    minutes: float | None = None
    batch: int = 8
    lr: float = 1e-4
    seed: int = 0
    camera: str | None = None
    device: str = "auto"
    save_every: int = 500
    rotation: str | None = "rot6d"

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        if self.steps < 1 or self.batch < 1 or self.save_every < 1:
            raise ValueError("steps, batch and save_every must be >= 1")
        if self.rotation not in (None, "rot6d", "axis_angle", "quat_xyzw"):
            raise ValueError(f"rotation must be rot6d, axis_angle, quat_xyzw or null, got {self.rotation!r}")
