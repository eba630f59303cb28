"""The image-encoder check: a fresh encoder's keypoints lie inside the grid and one driven to
one-cell softmaxes is reported saturated; the spread is zero for one image repeated."""

import pytest
import torch

from _tiny_diffusion import tiny_diffusion as _policy

from r2rdreamer.policy.diagnose import describe, encoder_response, fresh_encoder, image_encoder


def test_saturated_keypoints_are_counted_and_the_spread_is_over_images():
    policy = _policy()
    encoder = image_encoder(policy)
    images = torch.randn(6, 3, 64, 64)
    fresh = encoder_response(encoder, images)
    assert fresh.feature_map == (2, 2)  # ResNet-18's stride 32 over a 56x56 crop
    assert fresh.saturated < 0.05 and fresh.edge < 0.5 and fresh.spread > 0
    assert encoder_response(encoder, images[:1].expand(4, -1, -1, -1)).spread == pytest.approx(0.0, abs=1e-6)
    assert encoder.training  # the check leaves the mode as it found it
    last_norm = [m for m in encoder.backbone.modules() if isinstance(m, torch.nn.GroupNorm)][-1]
    with torch.no_grad():  # a huge last feature map: every keypoint's softmax picks one cell
        last_norm.weight.mul_(1e4)
        last_norm.bias.add_(torch.linspace(-1e4, 1e4, last_norm.bias.numel()))
    blind = encoder_response(encoder, images)
    assert blind.saturated > 0.95 and blind.edge > 0.99
    state = torch.random.get_rng_state()
    reference = encoder_response(fresh_encoder(policy), images)
    assert reference.saturated < 0.05 and reference.spread > 0
    assert torch.equal(torch.random.get_rng_state(), state)  # the fresh encoder's seed is its own
    assert not encoder.backbone._forward_hooks and not encoder.pool._forward_hooks  # the check's hooks are gone


def test_a_larger_image_gives_a_larger_map():
    assert encoder_response(image_encoder(_policy(128)), torch.randn(2, 3, 128, 128)).feature_map == (4, 4)


def test_images_of_the_wrong_shape_are_refused():
    encoder = image_encoder(_policy())
    for bad in (torch.randn(1, 3, 64, 64), torch.randn(4, 1, 64, 64), torch.randn(3, 64, 64)):
        with pytest.raises(ValueError, match="images must be"):
            encoder_response(encoder, bad)


def test_training_reports_its_image_encoder_against_a_fresh_one(two_demos, tmp_path):
    import json

    from r2rdreamer.policy.config import PolicyTrainConfig
    from r2rdreamer.policy.train import train_policy

    lines: list[str] = []
    run = train_policy(two_demos, tmp_path / "run", PolicyTrainConfig(steps=2, overrides={"down_dims": [16, 32, 64]}),
                       log=lines.append)
    check = json.loads((run / "run.json").read_text())["image_encoder"]
    assert check["feature_map"] == [2, 2] and 0 <= check["saturated"] <= 1 and 0 <= check["edge"] <= 1
    assert check["spread"] > 0 and check["spread_at_init"] > 0  # two scenes, told apart by both encoders
    assert any(line.startswith("image encoder on 2 episodes' first frames: feature map 2x2") for line in lines)


def test_the_line_gives_the_share_of_a_fresh_spread_and_survives_identical_scenes():
    check = {"feature_map": [2, 2], "saturated": 0.5, "edge": 0.9, "spread": 0.002, "saturated_at_init": 0.0,
             "edge_at_init": 0.2, "spread_at_init": 0.01}
    assert "50% of its keypoints" in describe(check, "2 episodes") and "(20% of a fresh encoder's)" in describe(check, "x")
    assert "the first frames do not differ" in describe({**check, "spread": 0.0, "spread_at_init": 0.0}, "x")
