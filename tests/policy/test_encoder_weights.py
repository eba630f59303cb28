"""Encoder weights on their own: a saved encoder loads back exactly (the coordinate grid stays the
policy's, so another crop fits), ``policy train``'s ``encoder_weights`` starts the policy's encoder
from a file or from another run, ``encoder_frozen`` keeps it as it started while the rest trains, and
every bad file or setting exits 2 naming its field."""

import json

import pytest
import torch
from _tiny_diffusion import tiny_diffusion as _policy

from r2rdreamer.cli import main
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.diagnose import image_encoder
from r2rdreamer.policy.encoder import cut_encoder
from r2rdreamer.policy.encoder_weights import GRID, learned_state, load_encoder_weights, read_encoder, save_encoder

TINY = {"down_dims": [16, 32, 64]}


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_saved_encoder_loads_back_exactly_and_keeps_the_policys_grid(tmp_path):
    src, dst = _policy(64, seed=0), _policy(80, seed=1)  # a 56x56 and a 72x72 crop: other grids, same weights
    for p in (src, dst):
        cut_encoder(image_encoder(p), 2, p.config)
    grid = image_encoder(dst).pool.pos_grid.clone()
    assert grid.shape != image_encoder(src).pool.pos_grid.shape
    save_encoder(image_encoder(src), tmp_path / "enc.safetensors")
    state, stages = read_encoder(tmp_path / "enc.safetensors")
    assert stages == 2 and GRID not in state and _same(state, learned_state(image_encoder(src)))
    unet_before = {k: v.clone() for k, v in dst.diffusion.unet.state_dict().items()}
    load_encoder_weights(dst, tmp_path / "enc.safetensors")
    assert _same(learned_state(image_encoder(dst)), state)
    assert torch.equal(image_encoder(dst).pool.pos_grid, grid)
    assert _same(dst.diffusion.unet.state_dict(), unet_before)  # only the encoder changes
    images = torch.rand(2, 3, 56, 56)
    image_encoder(src).eval()
    image_encoder(dst).eval()
    with torch.no_grad():  # the same crop through both: the same features
        assert torch.allclose(image_encoder(src).backbone(images), image_encoder(dst).backbone(images))


def test_bad_files_are_refused_with_the_reason(tmp_path):
    policy = _policy(64)
    with pytest.raises(ValueError, match="no such file"):
        load_encoder_weights(policy, tmp_path / "none.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"not safetensors at all")
    with pytest.raises(ValueError, match="not a safetensors file"):
        load_encoder_weights(policy, tmp_path / "junk.safetensors")
    from safetensors.torch import save_file

    save_file({"a": torch.zeros(1)}, str(tmp_path / "other.safetensors"))
    with pytest.raises(ValueError, match="not an image encoder's weights"):
        load_encoder_weights(policy, tmp_path / "other.safetensors")
    save_encoder(image_encoder(policy), tmp_path / "full.safetensors")  # all four stages
    cut = _policy(64)
    cut_encoder(image_encoder(cut), 2, cut.config)
    with pytest.raises(ValueError, match="of 4 residual stages, this policy's keeps 2"):
        load_encoder_weights(cut, tmp_path / "full.safetensors")
    wide = _policy(64)
    wide.config.spatial_softmax_num_keypoints = 16
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionRgbEncoder

    wide.diffusion.rgb_encoder = DiffusionRgbEncoder(wide.config)
    with pytest.raises(ValueError, match=r"pool\.nets\.weight is \(32, 512, 1, 1\), this policy's is \(16, 512, 1, 1\)"):
        load_encoder_weights(wide, tmp_path / "full.safetensors")
    with pytest.raises(ValueError, match="not a policy train run"):
        load_encoder_weights(policy, tmp_path)


def test_policy_train_starts_from_a_file_or_another_run(two_demos, tmp_path):
    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.train import train_policy

    donor = train_policy(two_demos, tmp_path / "donor", PolicyTrainConfig(steps=1, encoder_stages=2, overrides=TINY),
                         log=lambda line: None)
    donor_state = learned_state(image_encoder(load_run(donor)[0]))
    save_encoder(image_encoder(load_run(donor)[0]), tmp_path / "enc.safetensors")
    for source in (tmp_path / "enc.safetensors", donor):
        config = PolicyTrainConfig(steps=1, encoder_stages=2, overrides=TINY, encoder_weights=str(source), lr=1e-12,
                                   seed=3)
        run = train_policy(two_demos, tmp_path / f"from_{source.name}", config, log=lambda line: None)
        assert json.loads((run / "run.json").read_text())["config"]["encoder_weights"] == str(source)
        got = learned_state(image_encoder(load_run(run)[0]))  # one step at lr 1e-12: still the donor's encoder
        assert all(torch.allclose(got[k].float(), v.float(), atol=1e-6) for k, v in donor_state.items())
    fresh = train_policy(two_demos, tmp_path / "fresh", PolicyTrainConfig(steps=1, encoder_stages=2, overrides=TINY,
                                                                          lr=1e-12, seed=3), log=lambda line: None)
    fresh_state = learned_state(image_encoder(load_run(fresh)[0]))
    assert not all(torch.allclose(fresh_state[k].float(), v.float(), atol=1e-6) for k, v in donor_state.items())


def test_a_frozen_encoder_stays_as_it_started_while_the_rest_trains(two_demos, tmp_path):
    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.train import train_policy

    start = _policy(64)
    cut_encoder(image_encoder(start), 2, start.config)
    save_encoder(image_encoder(start), tmp_path / "enc.safetensors")
    state = learned_state(image_encoder(start))
    trained = {}
    for frozen, steps in ((True, 1), (True, 3), (False, 3)):
        config = PolicyTrainConfig(steps=steps, encoder_stages=2, overrides=TINY, lr=1e-3, seed=3, object_loss=1.0,
                                   encoder_weights=str(tmp_path / "enc.safetensors"), encoder_frozen=frozen)
        run = train_policy(two_demos, tmp_path / f"frozen_{frozen}_{steps}", config, log=lambda line: None)
        trained[frozen, steps] = load_run(run)[0]
    for steps in (1, 3):
        assert _same(learned_state(image_encoder(trained[True, steps])), state)  # bit for bit the file's
    assert not _same(learned_state(image_encoder(trained[False, 3])), state)  # the same steps unfrozen move it
    # and the rest trains: two more steps of the same run move the U-Net
    assert not _same(trained[True, 1].diffusion.unet.state_dict(), trained[True, 3].diffusion.unet.state_dict())


@pytest.mark.parametrize("text, message", [
    ("encoder_frozen: true", "encoder_frozen needs encoder_weights or pretrained"),
    ("encoder_frozen: yes please", "encoder_frozen: must be true or false"),
    ("encoder_weights: {missing}", "no such file"),
    ("encoder_weights: {junk}", "not a safetensors file"),
    ("encoder_weights: {full}\nencoder_stages: 2", "of 4 residual stages"),
    ("encoder_weights: ''", "encoder_weights must be a path or null"),
    ("preset: pi0\nencoder_weights: {full}", "encoder_weights is a Diffusion Policy setting"),
])
def test_bad_encoder_weights_exit_2_naming_the_field(dataset, tmp_path, capsys, text, message):
    save_encoder(image_encoder(_policy(64)), tmp_path / "full.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"junk")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.format(missing=tmp_path / "none.safetensors", junk=tmp_path / "junk.safetensors",
                               full=tmp_path / "full.safetensors") + "\noverrides: {down_dims: [16, 32, 64]}\n")
    assert main(["policy", "train", str(dataset), "--out", str(tmp_path / "r"), "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    field = "encoder_frozen" if text.startswith("encoder_frozen") else "encoder_weights"
    assert field in err and message in err and err.count("\n") == 1 and not (tmp_path / "r").exists()
