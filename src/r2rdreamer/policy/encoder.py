"""A shallower image encoder for Diffusion Policy: ResNet-18 cut after its first ``stages``
residual stages, with the spatial soft-argmax rebuilt on the finer feature map it leaves.

lerobot's ``DiffusionRgbEncoder`` always keeps all four stages, so its last feature map has 1/32 of
the crop's side: 2x2 for a 64x64 image (56x56 crop), 4x4 at 128x128. Keypoints on so coarse a grid
pile up at its edges (``r2rdreamer.policy.diagnose``). Cut after stage 2 the map has 1/8 of the
side (7x7 at 64x64) and the two dropped stages, about 45% of the network's multiply-adds at any
size, are not computed. The cut is applied to lerobot's own module in place, so the policy, its
training loop and its checkpoint format stay lerobot's.

A checkpoint does not record the cut in ``config.json`` (a lerobot ``DiffusionConfig``); it is
read back from the weights themselves (``stages_in``), so any ``load_diffusion`` of a cut policy
rebuilds the same network.
"""

from __future__ import annotations

import re
from pathlib import Path

import torch

STEM = 4  # conv1, norm, relu, max-pool: the backbone's children before its first residual stage
STAGES = 4  # ResNet's residual stages (layer1..layer4)
_BACKBONE_CHILD = re.compile(r"rgb_encoder\.(?:\d+\.)?backbone\.(\d+)\.")  # one camera's, or camera i's


def encoders(policy) -> list[torch.nn.Module]:
    """Every ``DiffusionRgbEncoder`` of a lerobot ``DiffusionPolicy`` (one, or one per camera)."""
    enc = policy.diffusion.rgb_encoder
    return list(enc) if isinstance(enc, torch.nn.ModuleList) else [enc]


def encoder_stages(encoder: torch.nn.Module) -> int:
    """How many residual stages an encoder's backbone keeps (4: lerobot's own)."""
    return len(encoder.backbone) - STEM


def cut_encoder(encoder: torch.nn.Module, stages: int, config) -> None:
    """Cut ``encoder`` (a ``DiffusionRgbEncoder`` of the ``DiffusionConfig`` ``config``) after
    ``stages`` residual stages, in place, and rebuild its spatial soft-argmax for the feature map
    that the config's crop (``crop_of``) now gives.

    The rebuilt pool draws its 1x1 convolution from torch's global generator, as lerobot's
    constructor does, so a seeded build stays reproducible."""
    from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax

    if not 1 <= stages <= STAGES:
        raise ValueError(f"stages must be 1..{STAGES}, got {stages}")
    have = encoder_stages(encoder)
    if stages > have:
        raise ValueError(f"the encoder keeps {have} stages; it cannot be cut to {stages}")
    if stages == have:
        return
    encoder.backbone = torch.nn.Sequential(*list(encoder.backbone.children())[:STEM + stages])
    with torch.no_grad():
        was = encoder.backbone.training
        fmap = encoder.backbone.eval()(torch.zeros(1, 3, *crop_of(config))).shape[1:]
        encoder.backbone.train(was)
    num_kp = encoder.pool._out_c
    encoder.pool = SpatialSoftmax(tuple(int(s) for s in fmap), num_kp=num_kp)


def crop_of(config) -> tuple[int, int]:
    """The (H, W) an encoder of a ``DiffusionConfig`` sees: its crop, else its resize, else the image."""
    if config.crop_shape is not None:
        return tuple(config.crop_shape)
    if getattr(config, "resize_shape", None) is not None:
        return tuple(config.resize_shape)
    return tuple(next(iter(config.image_features.values())).shape[1:])


def cut_policy(policy, stages: int | None) -> None:
    """Cut every image encoder of a ``DiffusionPolicy`` after ``stages`` stages (``None``: keep all)."""
    if stages is None:
        return
    for enc in encoders(policy):
        cut_encoder(enc, stages, policy.config)


def stages_in(keys) -> int | None:
    """The residual stages a ``DiffusionPolicy`` state dict's keys hold, or ``None`` when it holds
    all four (an uncut encoder)."""
    kept = {int(m.group(1)) for m in map(_BACKBONE_CHILD.search, keys) if m}
    if not kept:
        return None
    stages = max(kept) - STEM + 1
    return None if stages >= STAGES else stages


def load_diffusion(path: Path, config=None):
    """A ``DiffusionPolicy`` from a lerobot checkpoint folder (``config.json``, ``model.safetensors``),
    cut as its weights were saved; ``config`` replaces the folder's own (as ``from_pretrained``'s)."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
    from safetensors import safe_open

    path = Path(path)
    with safe_open(str(path / "model.safetensors"), framework="pt") as f:
        stages = stages_in(f.keys())
    if stages is None:
        return DiffusionPolicy.from_pretrained(path, config=config)
    cfg = config if config is not None else PreTrainedConfig.from_pretrained(path)
    policy = DiffusionPolicy(cfg)
    cut_policy(policy, stages)
    policy = DiffusionPolicy._load_as_safetensor(policy, str(path / "model.safetensors"), cfg.device, strict=True)
    return policy.to(cfg.device).eval()
