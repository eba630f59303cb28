"""Whether a Diffusion Policy's image encoder still tells images apart.

lerobot's ``DiffusionRgbEncoder`` pools ResNet-18's last feature map with a spatial soft-argmax:
each keypoint is the softmax-weighted mean of the map's cell centres, in ``[-1, 1]``. When
training makes a keypoint's softmax pick one cell, its coordinate sits at the grid's edge
(``|k| = 1``): it no longer moves with the image and passes almost no gradient. On the 2x2 map
of a 64x64 image's crop, build_bridge's trained policies have most of their keypoints there and
an encoder whose output varies less across scenes than a randomly initialised one's
(``docs/results.md``), and their actions do not follow the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from r2rdreamer.policy.encoder import cut_encoder, encoder_stages, encoders

SATURATED = 0.99  # |keypoint| above this is at the grid's edge (a one-cell softmax)


@dataclass(frozen=True)
class EncoderResponse:
    """Attributes:
        feature_map: ``(h, w)`` of the backbone's last feature map over the crop.
        saturated: share of keypoint coordinates with ``|k| > SATURATED``.
        edge: their mean ``|k|`` (0 at the grid's centre, 1 at its edge).
        spread: the encoder output's standard deviation over the images, mean over features.
    """

    feature_map: tuple[int, int]
    saturated: float
    edge: float
    spread: float


def image_encoder(policy) -> torch.nn.Module:
    """The (first camera's) ``DiffusionRgbEncoder`` of a lerobot ``DiffusionPolicy``."""
    return encoders(policy)[0]


def encoder_response(encoder: torch.nn.Module, images: torch.Tensor) -> EncoderResponse:
    """How an encoder responds to ``images`` ``(B, 3, H, W)``, ``B >= 2``, normalised as the
    policy's pre-processor does: its own forward pass at inference (centre crop), with the
    feature map and the keypoints read on the way."""
    if images.ndim != 4 or images.shape[0] < 2 or images.shape[1] != 3:
        raise ValueError(f"images must be (B >= 2, 3, H, W), got {tuple(images.shape)}")
    seen: dict[str, torch.Tensor] = {}
    hooks = [encoder.backbone.register_forward_hook(lambda m, i, o: seen.__setitem__("map", o)),
             encoder.pool.register_forward_hook(lambda m, i, o: seen.__setitem__("keypoints", o))]  # (B, K, 2)
    was_training = encoder.training
    encoder.eval()
    try:
        with torch.no_grad():
            out = encoder(images)
    finally:
        encoder.train(was_training)
        for h in hooks:
            h.remove()
    fmap, keypoints = seen["map"], seen["keypoints"]
    return EncoderResponse((int(fmap.shape[-2]), int(fmap.shape[-1])),
                           float((keypoints.abs() > SATURATED).float().mean()), float(keypoints.abs().mean()),
                           float(out.std(0).mean()))


def fresh_encoder(policy, seed: int = 0) -> torch.nn.Module:
    """A randomly initialised encoder of the same configuration and cut (the reference for ``spread``)."""
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionRgbEncoder

    with torch.random.fork_rng(devices=[]):  # the caller's random state stays as it was
        torch.manual_seed(seed)
        fresh = DiffusionRgbEncoder(policy.config)
        cut_encoder(fresh, encoder_stages(image_encoder(policy)), policy.config)
        return fresh


def first_frame_check(policy, pre, data, episodes) -> dict:
    """``encoder_response`` of the trained encoder and of a fresh one on the first frame of each
    of ``episodes`` (>= 2) of ``data`` (a dataset of training samples, lerobot's episode index in
    ``data.base.meta``), normalised by the pre-processor ``pre`` as in training: the arm at one
    pose, only the scene differs. ``spread_at_init`` is the fresh encoder's spread; figures are
    rounded to 4 decimals."""
    key = list(policy.config.image_features)[0]
    rows_of = data.base.meta.episodes
    frames = [data[int(rows_of[e]["dataset_from_index"])] for e in episodes]
    images = pre(torch.utils.data.default_collate(frames))[key][:, -1]  # the current frame of each
    trained = encoder_response(image_encoder(policy), images)
    fresh = encoder_response(fresh_encoder(policy).to(images.device), images)
    figures = {"saturated": trained.saturated, "edge": trained.edge, "spread": trained.spread,
               "saturated_at_init": fresh.saturated, "edge_at_init": fresh.edge, "spread_at_init": fresh.spread}
    return {"feature_map": list(trained.feature_map), **{k: round(v, 4) for k, v in figures.items()}}


def describe(check: dict, episodes: str) -> str:
    """One line for a ``first_frame_check`` on ``episodes`` (e.g. ``"episodes 0-4"``)."""
    ratio = (f" ({check['spread'] / check['spread_at_init']:.0%} of a fresh encoder's)" if check["spread_at_init"] > 0
             else " (a fresh encoder's is 0: the first frames do not differ)")
    return (f"image encoder on {episodes}' first frames: feature map {check['feature_map'][0]}x"
            f"{check['feature_map'][1]}, {100 * check['saturated']:.0f}% of its keypoints at the grid's edge "
            f"(a fresh encoder: {100 * check['saturated_at_init']:.0f}%), mean |keypoint| {check['edge']:.2f} "
            f"(fresh: {check['edge_at_init']:.2f}; 1 is the edge), output spread over the scenes "
            f"{check['spread']:.4f}{ratio}")
