"""The cut image encoder: ResNet-18 after 2 stages leaves a 7x7 map over a 56x56 crop with the same
feature size; the cut is read back from the weights, so a trained cut policy reloads, evaluates and
warm-restarts as it was; bad settings exit 2 naming ``encoder_stages``."""

import json

import pytest
import torch
from _tiny_diffusion import tiny_diffusion as _policy

from r2rdreamer.cli import main
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.diagnose import encoder_response, fresh_encoder, image_encoder
from r2rdreamer.policy.encoder import cut_encoder, encoder_stages, stages_in


@pytest.mark.parametrize("stages, side", [(1, 14), (2, 7), (3, 4)])
def test_a_cut_encoder_has_a_finer_map_and_the_same_feature(stages, side):
    policy = _policy(64)  # a 56x56 crop
    encoder = image_encoder(policy)
    width = encoder.feature_dim
    cut_encoder(encoder, stages, policy.config)
    assert encoder_stages(encoder) == stages
    images = torch.rand(3, 3, 64, 64)
    assert encoder_response(encoder, images).feature_map == (side, side)
    assert encoder(images).shape == (3, width)


def test_cutting_to_all_stages_changes_nothing_and_a_longer_cut_is_refused():
    policy = _policy(64)
    encoder = image_encoder(policy)
    before = {k: v.clone() for k, v in encoder.state_dict().items()}
    cut_encoder(encoder, 4, policy.config)
    assert all(torch.equal(before[k], v) for k, v in encoder.state_dict().items())
    cut_encoder(encoder, 2, policy.config)
    with pytest.raises(ValueError, match="keeps 2 stages"):
        cut_encoder(encoder, 3, policy.config)
    with pytest.raises(ValueError, match="stages must be 1..4"):
        cut_encoder(encoder, 0, policy.config)


def test_the_cut_is_read_from_the_weights():
    policy = _policy(64)
    assert stages_in(policy.state_dict()) is None
    cut_encoder(image_encoder(policy), 2, policy.config)
    assert stages_in(policy.state_dict()) == 2
    per_camera = ["diffusion.rgb_encoder.0.backbone.5.1.conv2.weight", "diffusion.rgb_encoder.1.backbone.4.0.bn1.bias"]
    assert stages_in(per_camera) == 2 and stages_in(["diffusion.unet.x"]) is None


def test_a_cut_policy_trains_reloads_evaluates_and_warm_restarts(two_demos, tmp_path, capsys):
    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.train import train_policy

    config = PolicyTrainConfig(steps=2, encoder_stages=2, overrides={"down_dims": [16, 32, 64]})
    run = train_policy(two_demos, tmp_path / "run", config, log=lambda line: None)
    meta = json.loads((run / "run.json").read_text())
    assert meta["config"]["encoder_stages"] == 2 and meta["image_encoder"]["feature_map"] == [7, 7]
    policy, _, _, _ = load_run(run)
    assert encoder_stages(image_encoder(policy)) == 2
    assert encoder_stages(fresh_encoder(policy)) == 2  # the check's reference has the same cut
    assert main(["policy", "eval", str(run), "--trials", "1", "--max-steps", "4", "--videos", "0"]) == 0
    # a warm restart keeps the checkpoint's cut; asking for a longer one is an input error
    warm = train_policy(two_demos, tmp_path / "warm", PolicyTrainConfig(steps=1, pretrained=str(run / "policy"),
                                                                         overrides=config.overrides), log=lambda line: None)
    assert encoder_stages(image_encoder(load_run(warm)[0])) == 2
    longer = tmp_path / "longer.yaml"
    longer.write_text(f"preset: cpu\nencoder_stages: 3\npretrained: {run / 'policy'}\n"
                      "overrides: {down_dims: [16, 32, 64]}\n")
    capsys.readouterr()
    assert main(["policy", "train", str(two_demos), "--out", str(tmp_path / "r"), "--config", str(longer)]) == 2
    assert "encoder_stages" in capsys.readouterr().err and not (tmp_path / "r").exists()


@pytest.mark.parametrize("text, message", [("encoder_stages: 5", "encoder_stages must be 1..4"),
                                           ("encoder_stages: 0", "encoder_stages must be 1..4"),
                                           ("preset: pi0\nencoder_stages: 2", "encoder_stages is a Diffusion Policy")])
def test_bad_encoder_stages_exit_2_naming_the_field(dataset, tmp_path, capsys, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text + "\n")
    assert main(["policy", "train", str(dataset), "--out", str(tmp_path / "r"), "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not (tmp_path / "r").exists()


def test_a_warm_restart_from_a_checkpoint_of_other_shapes_exits_2(two_demos, tmp_path, capsys):
    from r2rdreamer.policy.train import train_policy

    run = train_policy(two_demos, tmp_path / "run", PolicyTrainConfig(steps=1, overrides={"down_dims": [16, 32, 64]}),
                       log=lambda line: None)
    other = tmp_path / "other.yaml"
    other.write_text(f"preset: cpu\npretrained: {run / 'policy'}\noverrides: {{down_dims: [8, 16, 32]}}\n")
    capsys.readouterr()
    assert main(["policy", "train", str(two_demos), "--out", str(tmp_path / "r"), "--config", str(other)]) == 2
    err = capsys.readouterr().err
    assert "does not fit this config" in err and "size mismatch" in err and err.count("\n") == 1
    assert str(run / "policy") in err and not (tmp_path / "r").exists()


def test_only_a_state_dict_mismatch_becomes_an_input_error(tmp_path):
    from r2rdreamer.core.errors import InputError
    from r2rdreamer.policy.models import STATE_DICT_ERROR, _load

    for name in ("config.json", "model.safetensors"):
        (tmp_path / name).write_text("{}")

    def failing(message):
        def load(path, config=None):
            raise RuntimeError(message)
        return load

    with pytest.raises(RuntimeError, match="out of memory"):  # another failure is not called a mismatch
        _load(None, None, str(tmp_path), load=failing("CUDA out of memory"))
    report = f"{STATE_DICT_ERROR} for DiffusionPolicy:\n\tsize mismatch for a: x.\n\tMissing key(s): b."
    with pytest.raises(InputError, match=r"does not fit this config: size mismatch for a: x \(and 1 more\)"):
        _load(None, None, str(tmp_path), load=failing(report))
