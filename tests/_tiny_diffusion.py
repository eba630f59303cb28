"""A tiny random-initialised lerobot ``DiffusionPolicy`` of the ``cpu`` preset's encoder (ResNet-18,
group norm, a crop of 0.9 of the image) with a small UNet, for the encoder tests."""

import torch


def tiny_diffusion(size: int = 64, seed: int = 0):
    """A ``DiffusionPolicy`` over a ``size`` x ``size`` front camera and an 8-d state, 10-d actions."""
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    crop = int(size * 0.9) // 4 * 4
    cfg = DiffusionConfig(input_features={"observation.state": PolicyFeature(FeatureType.STATE, (8,)),
                                          "observation.images.front": PolicyFeature(FeatureType.VISUAL, (3, size, size))},
                          output_features={"action": PolicyFeature(FeatureType.ACTION, (10,))}, down_dims=(16, 32, 64),
                          crop_shape=(crop, crop), pretrained_backbone_weights=None, use_group_norm=True, device="cpu")
    torch.manual_seed(seed)
    return DiffusionPolicy(cfg)
