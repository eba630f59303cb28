"""Policy training settings (``r2rdreamer policy train``) and the Diffusion Policy presets.

- ``cpu``: what this 2-core machine trains in about a second per step at batch 8 at 96x96
  (a ResNet-18 trained from scratch with group norm, a UNet of ``down_dims`` 64-128-256, DDIM with
  10 inference steps). Smaller than Diffusion Policy's published setting: expect a weaker policy.
- ``standard``: lerobot's Diffusion Policy defaults (UNet 512-1024-2048, DDPM 100 steps), for a GPU.
- ``pi0``: lerobot's pi0 (PaliGemma 2B + the 300M action expert, chunks of 50 actions), for a GPU,
  fine-tuned from ``pretrained`` (a local lerobot pi0 checkpoint) or trained from random weights.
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
    "pi0": dict(paligemma_variant="gemma_2b", action_expert_variant="gemma_300m", chunk_size=50, n_action_steps=50),
}
POLICY_TYPES = {"cpu": "diffusion", "standard": "diffusion", "pi0": "pi0"}  # lerobot's policy type per preset
MIN_CROP_SIDE = 16  # the smallest image_crop or image_resize side (the random crop and ResNet's stride need a few pixels)
CROP = 0.9  # random crop share of the image in training (centre crop at inference), as Diffusion Policy does


@dataclass(frozen=True)
class PolicyTrainConfig:
    """Attributes:
        preset: ``cpu``, ``standard`` or ``pi0`` (``PRESETS``); overrides: fields of the preset's
            lerobot config (``DiffusionConfig`` or ``PI0Config``).
        steps, minutes: the step budget and an optional wall-clock budget (stops early).
        batch, lr, seed: the optimiser's batch, learning rate (default: 1e-4 for Diffusion Policy,
            pi0's own 2.5e-5) and every random draw's seed.
        pretrained: a local lerobot checkpoint folder to start from (pi0: e.g. ``lerobot/pi0_base``).
        tokenizer: a local folder with PaliGemma's tokenizer (pi0; default: fetched from the Hub).
        camera: the camera feature to train on (default: the dataset's first camera).
        device: ``auto`` (CUDA when present), ``cpu`` or ``cuda``; save_every: the period, in steps,
            of the loss log and of the training state a killed run resumes from.
        rotation: the rotation encoding the policy learns for end-effector actions (``rot6d``,
            continuous; ``axis_angle`` / ``quat_xyzw`` are the alternatives; ``None`` keeps the
            dataset's), see ``r2rdreamer.policy.actions``.
        ema: the maximum decay of an exponential moving average of the weights, saved as the
            policy (Diffusion Policy evaluates its EMA weights); ``None``: the last weights.
        lr_schedule: ``constant``, or ``cosine`` (lerobot's Diffusion Policy schedule: linear
            warm-up over ``warmup_steps``, then a cosine decay to 0 at the last step).
        min_range: the narrowest range the normaliser stretches to [-1, 1], per state and action
            dimension, in its units (``r2rdreamer.policy.actions.floor_spread``): narrower ones
            (a top-down gripper's tilt) are widened to it instead of blown up; 0 turns it off.
        state_noise: the standard deviation of Gaussian noise added to the normalised
            proprioceptive state of every training sample (Diffusion Policy: [-1, 1] per
            dimension); 0: none. It keeps the state from standing in for the image (a policy that
            reads where the arm is heading from its joint history can fit its demos without
            looking at the objects, then cannot generalise).
        encoder_stages: Diffusion Policy only: how many of ResNet-18's four residual stages the
            image encoder keeps (``r2rdreamer.policy.encoder``); fewer stages leave a finer feature
            map for the spatial soft-argmax (1/8 of the crop's side at 2, 1/32 at 4) and cost less
            to run. ``None``: all four, lerobot's encoder (or, from ``pretrained``, its cut).
        image_crop: ``[top, left, height, width]``, pixels of the training camera's images: the
            window the policy sees, cut by lerobot's ``ImageCropResizeProcessorStep`` as the first
            step of the saved preprocessor, so training, ``policy eval`` and anything that loads
            the run see the same window. A window on the table gives the objects more pixels per
            pixel of compute than the whole frame at a higher size; ``None``: the whole image.
        image_resize: Diffusion Policy only: ``[height, width]``, the size in pixels its image
            encoder resizes the (cropped) images to before anything else (lerobot's
            ``resize_shape``, bilinear with antialiasing; the random crop is then ``CROP`` of the
            resized image). A camera's full-resolution recording, the resolution augmentation
            lifts depth and re-renders the arm at, then trains a small-image policy, and
            ``policy eval`` renders at the recording's size; ``None``: the images as recorded.
        object_loss: Diffusion Policy only: the weight of an auxiliary loss that teaches the image
            encoder where the task's objects start (``r2rdreamer.policy.objects``: a linear head on
            its features regresses every object's initial world (x, y), standardised, on the frames
            before the first grasp), added to the denoising loss; the head is not part of the saved
            policy. Needs datasets with simulator provenance. 0: off.
        encoder_weights: Diffusion Policy only: where the image encoder starts instead of from
            random weights (``r2rdreamer.policy.encoder_weights``): an encoder weights file
            (safetensors, as ``benchmarks/localisation_probe.py --save-encoder`` writes), or a
            trained ``policy train`` run whose encoder to take. Its stage count must be the
            policy's ``encoder_stages``. ``None``: random weights.
        encoder_frozen: Diffusion Policy only: keep the image encoder as it starts
            (``encoder_weights`` or ``pretrained``, one of which it needs) and train the rest, so
            what a pretraining taught the encoder is not traded for fitting the demos.
        object_state: Diffusion Policy only: also give the policy every task object's start pose
            (``observation.environment_state``, ``r2rdreamer.policy.object_state``), read from the
            episodes' simulator provenance in training and from the trial's configuration in
            ``policy eval``: exact information no camera gives, the ceiling of what locating the
            objects can buy a policy on the same demos. Needs datasets with simulator provenance.
        images: whether the policy sees the camera (Diffusion Policy may go without, given
            ``object_state``: a state-only policy, much cheaper to train and to roll out).
        patience, keep_best: with held-out demos (``policy train --val``): stop once ``patience``
            held-out scores in a row (one every ``save_every`` steps) have not lowered the lowest
            so far (0: train the whole schedule), and save the weights (the EMA's, with ``ema``)
            that scored the lowest instead of the last (``r2rdreamer.policy.validate.BestHeldOut``).
            The schedule (warm-up, cosine decay) stays the one of ``steps``.
    """

    preset: str = "cpu"
    overrides: dict[str, Any] | None = None
    steps: int = 5000
    minutes: float | None = None
    batch: int = 8
    lr: float | None = None
    seed: int = 0
    camera: str | None = None
    device: str = "auto"
    save_every: int = 500
    rotation: str | None = "rot6d"
    pretrained: str | None = None
    tokenizer: str | None = None
    ema: float | None = None
    lr_schedule: str = "constant"
    warmup_steps: int = 500
    min_range: float = 0.01
    state_noise: float = 0.0
    encoder_stages: int | None = None
    image_crop: tuple[int, int, int, int] | None = None
    image_resize: tuple[int, int] | None = None
    object_loss: float = 0.0
    encoder_weights: str | None = None
    encoder_frozen: bool = False
    object_state: bool = False
    images: bool = True
    patience: int = 0
    keep_best: bool = False

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        for name in ("steps", "batch", "save_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.minutes is not None and not self.minutes > 0:
            raise ValueError(f"minutes must be > 0 or null, got {self.minutes}")
        if self.min_range < 0:
            raise ValueError(f"min_range must be >= 0, got {self.min_range}")
        if not self.state_noise >= 0:
            raise ValueError(f"state_noise must be >= 0, got {self.state_noise}")
        if not self.object_loss >= 0:
            raise ValueError(f"object_loss must be >= 0, got {self.object_loss}")
        if self.object_loss and POLICY_TYPES[self.preset] != "diffusion":
            raise ValueError(f"object_loss is a Diffusion Policy setting; preset {self.preset!r} has none")
        if self.encoder_weights is not None:
            if not isinstance(self.encoder_weights, str) or not self.encoder_weights:
                raise ValueError(f"encoder_weights must be a path or null, got {self.encoder_weights!r}")
            if POLICY_TYPES[self.preset] != "diffusion":
                raise ValueError(f"encoder_weights is a Diffusion Policy setting; preset {self.preset!r} has none")
        if not isinstance(self.encoder_frozen, bool):
            raise ValueError(f"encoder_frozen must be true or false, got {self.encoder_frozen!r}")
        if self.encoder_frozen:
            if POLICY_TYPES[self.preset] != "diffusion":
                raise ValueError(f"encoder_frozen is a Diffusion Policy setting; preset {self.preset!r} has none")
            if self.encoder_weights is None and self.pretrained is None:
                raise ValueError("encoder_frozen needs encoder_weights or pretrained: a random encoder kept fixed "
                                 "would never learn")
        if isinstance(self.patience, bool) or not isinstance(self.patience, int) or self.patience < 0:
            raise ValueError(f"patience must be an integer >= 0, got {self.patience!r}")
        for name in ("object_state", "images", "keep_best"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.object_state and POLICY_TYPES[self.preset] != "diffusion":
            raise ValueError(f"object_state is a Diffusion Policy setting; preset {self.preset!r} has none")
        if not self.images:
            if not self.object_state:
                raise ValueError("images: false needs object_state: true (the policy must see the camera or the "
                                 "objects)")
            image_only = [n for n in ("object_loss", "encoder_weights", "encoder_frozen", "encoder_stages",
                                      "image_crop", "image_resize") if getattr(self, n)]
            if image_only:
                raise ValueError(f"{', '.join(image_only)} set for a policy without images (images: false)")
        if self.encoder_stages is not None:
            if POLICY_TYPES[self.preset] != "diffusion":
                raise ValueError(f"encoder_stages is a Diffusion Policy setting; preset {self.preset!r} has none")
            if not 1 <= self.encoder_stages <= 4:
                raise ValueError(f"encoder_stages must be 1..4 or null, got {self.encoder_stages}")
        if self.image_crop is not None:
            crop = self.image_crop
            if (not isinstance(crop, (list, tuple)) or len(crop) != 4
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in crop)):
                raise ValueError(f"image_crop must be [top, left, height, width] in pixels, got {crop!r}")
            if crop[0] < 0 or crop[1] < 0 or crop[2] < MIN_CROP_SIDE or crop[3] < MIN_CROP_SIDE:
                raise ValueError(f"image_crop must have top, left >= 0 and a height and width of at least "
                                 f"{MIN_CROP_SIDE} pixels, got {list(crop)}")
        if self.image_resize is not None:
            if POLICY_TYPES[self.preset] != "diffusion":
                raise ValueError(f"image_resize is a Diffusion Policy setting; preset {self.preset!r} resizes "
                                 "its images itself")
            size = self.image_resize
            if (not isinstance(size, (list, tuple)) or len(size) != 2
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in size)):
                raise ValueError(f"image_resize must be [height, width] in pixels, got {size!r}")
            if min(size) < MIN_CROP_SIDE:
                raise ValueError(f"image_resize must be at least {MIN_CROP_SIDE} pixels on each side, got {list(size)}")
        if self.ema is not None and not 0.0 < self.ema < 1.0:
            raise ValueError(f"ema must be in (0, 1) or null, got {self.ema}")
        if self.lr_schedule not in ("constant", "cosine"):
            raise ValueError(f"lr_schedule must be constant or cosine, got {self.lr_schedule!r}")
        if self.rotation not in (None, "rot6d", "axis_angle", "quat_xyzw"):
            raise ValueError(f"rotation must be rot6d, axis_angle, quat_xyzw or null, got {self.rotation!r}")
