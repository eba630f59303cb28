"""The open-loop fit of a trained policy on a dataset (``r2rdreamer.policy.validate``) and the
held-out gap script (``benchmarks/heldout_gap.py``)."""

import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.errors import InputError
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.rollout import load_run
from r2rdreamer.policy.train import train_policy
from r2rdreamer.policy.validate import chunk_positions, fit, policy_dataset, spread_frames

SMALL = {"down_dims": [16, 32, 64]}
SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "heldout_gap.py"


@pytest.fixture(scope="module")
def state_run(two_demos, tmp_path_factory):
    """A 3-step Diffusion Policy on the state and the object state, without images."""
    config = PolicyTrainConfig(steps=3, batch=8, seed=1, overrides=SMALL, images=False, object_state=True)
    return train_policy(two_demos, tmp_path_factory.mktemp("fit") / "run", config, log=lambda line: None)


@pytest.fixture(scope="module")
def image_run(two_demos, tmp_path_factory):
    """A 2-step Diffusion Policy on the front camera and the state."""
    config = PolicyTrainConfig(steps=2, batch=8, seed=1, overrides=SMALL)
    return train_policy(two_demos, tmp_path_factory.mktemp("fit_img") / "run", config, log=lambda line: None)


def test_frames_are_spread_from_the_first_to_the_last():
    assert spread_frames(10, 4).tolist() == [0, 3, 6, 9]
    assert spread_frames(3, 8).tolist() == [0, 1, 2]  # no more than the dataset has, each once
    with pytest.raises(ValueError, match="frames must be >= 1"):
        spread_frames(10, 0)


def test_the_demo_chunk_decodes_to_the_datasets_own_positions(state_run, two_demos):
    policy, pre, post, meta = load_run(state_run)
    data = policy_dataset(policy, meta, two_demos)
    items = torch.utils.data.default_collate([data[i] for i in (0, 40, len(data) - 1)])
    raw = items["action"].numpy()  # the policy's layout, in metres
    spec = ActionSpec.from_dict(meta["policy_action_spec"])
    T, _ = spec.decode(raw.reshape(-1, raw.shape[-1]))
    positions = chunk_positions(post, pre(items)["action"], spec)
    assert positions.shape == (3, raw.shape[1], 3)
    assert np.allclose(positions.reshape(-1, 3), T[:, :3, 3], atol=1e-5)  # normalised and back


@pytest.mark.parametrize("which", ["state_run", "image_run"])
def test_the_fit_is_the_training_loss_under_its_seed_and_repeats(which, request, two_demos):
    run = request.getfixturevalue(which)
    policy, pre, post, meta = load_run(run)
    first = fit(policy, pre, post, meta, two_demos, frames=12, batch=12, seed=5)
    assert first == fit(policy, pre, post, meta, two_demos, frames=12, batch=12, seed=5)
    assert first.frames == 12 and first.episodes == 2 and first.dataset == str(two_demos)
    data = policy_dataset(policy, meta, two_demos)
    items = torch.utils.data.default_collate([data[int(i)] for i in spread_frames(len(data), 12)])
    torch.manual_seed(5)
    with torch.no_grad():
        loss, _ = policy.forward(pre(items))
    assert first.loss == pytest.approx(float(loss), rel=1e-6)
    lo, median, hi = first.position_error_m
    assert 0 < lo <= median <= hi < 2.0  # an untrained policy misses its demos, within the table's reach
    assert fit(policy, pre, post, meta, two_demos, frames=12, batch=12, seed=6).loss != first.loss


def test_a_dataset_of_other_actions_or_none_is_refused_naming_it(state_run, two_demos, tmp_path):
    policy, _, _, meta = load_run(state_run)
    with pytest.raises(InputError, match="not a LeRobot dataset") as err:
        policy_dataset(policy, meta, tmp_path)
    assert str(tmp_path) in str(err.value)
    other = {**meta, "action_spec": {**meta["action_spec"], "rotation": "quat_xyzw"}}
    with pytest.raises(InputError, match="the run was trained on") as err:
        policy_dataset(policy, other, two_demos)
    assert str(two_demos) in str(err.value)
    blind = {**meta, "images": True, "camera_key": "observation.images.wrist"}
    with pytest.raises(InputError, match="has no observation.images.wrist") as err:
        policy_dataset(policy, blind, two_demos)
    assert str(two_demos) in str(err.value)
    elsewhere = {**meta, "object_state": {**meta["object_state"], "task": "pot_food"}}
    with pytest.raises(InputError, match="of task 'build_bridge', the run's of 'pot_food'"):
        policy_dataset(policy, elsewhere, two_demos)


def run_script(monkeypatch, *args) -> None:
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), *map(str, args)])
    runpy.run_path(str(SCRIPT), run_name="__main__")


def test_the_script_writes_both_fits_and_their_ratios(state_run, dataset, tmp_path, monkeypatch, capsys):
    log = tmp_path / "gap.jsonl"
    run_script(monkeypatch, state_run, "--heldout", dataset, "--frames", "8", "--log", log)
    out = capsys.readouterr().out
    assert "training demos: 8 frames of 2 demos" in out and "held-out demos: 8 frames of 1 demos" in out
    row = json.loads(log.read_text())
    assert row["loss_ratio"] == round(row["heldout"]["loss"] / row["training"]["loss"], 2)
    assert row["position_error_ratio"] == round(row["heldout"]["position_error_m"][1]
                                                / row["training"]["position_error_m"][1], 2)


def test_the_script_refuses_the_training_dataset_as_held_out(state_run, two_demos, monkeypatch, capsys):
    with pytest.raises(SystemExit) as stop:
        run_script(monkeypatch, state_run, "--heldout", two_demos)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "is the run's own training dataset" in err and str(two_demos) in err


class Killed(Exception):
    pass


def test_the_held_out_loss_is_logged_on_the_saved_weights_and_changes_no_training(two_demos, dataset, tmp_path):
    from r2rdreamer.policy.validate import HeldOutLoss
    from safetensors.torch import load_file

    config = PolicyTrainConfig(steps=4, save_every=2, batch=8, ema=0.99, seed=5, overrides=SMALL)
    plain = train_policy(two_demos, tmp_path / "plain", config, log=lambda line: None)
    lines: list[str] = []
    run = train_policy(two_demos, tmp_path / "val", config, log=lines.append, validation=dataset)
    a, b = load_file(plain / "policy" / "model.safetensors"), load_file(run / "policy" / "model.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)  # the same weights with or without it
    assert (run / "log.jsonl").read_text() == (plain / "log.jsonl").read_text()
    meta = json.loads((run / "run.json").read_text())
    assert json.loads((plain / "run.json").read_text())["validation"] is None
    held = meta["validation"]
    assert held["dataset"] == str(dataset) and held["episodes"] == 1 and held["seed"] == 5
    assert [s for s, _ in held["losses"]] == [2, 4]
    assert [line for line in lines if "held-out loss" in line] == [line for line in lines if line.startswith("step ")]
    policy, pre, _, saved = load_run(run)  # the last figure is the saved (EMA) policy's, in eval mode
    assert HeldOutLoss(policy, saved, dataset, seed=5)(policy, pre) == pytest.approx(held["losses"][-1][1], rel=1e-5)


def test_a_resumed_training_keeps_its_held_out_history(two_demos, dataset, tmp_path):
    config = PolicyTrainConfig(steps=4, save_every=2, batch=8, seed=5, overrides=SMALL)
    whole = train_policy(two_demos, tmp_path / "whole", config, log=lambda line: None, validation=dataset)

    def kill_at_2(line: str) -> None:
        if line.startswith("step 2:"):
            raise Killed(line)

    with pytest.raises(Killed):
        train_policy(two_demos, tmp_path / "run", config, log=kill_at_2, validation=dataset)
    with pytest.raises(InputError, match="checkpoint of another training"):  # resumed without it: another training
        train_policy(two_demos, tmp_path / "run", config, log=lambda line: None)
    run = train_policy(two_demos, tmp_path / "run", config, log=lambda line: None, validation=dataset)
    assert (json.loads((run / "run.json").read_text())["validation"]["losses"]
            == json.loads((whole / "run.json").read_text())["validation"]["losses"])


def test_a_bad_held_out_dataset_exits_2_naming_it_and_writes_nothing(two_demos, tmp_path, capfd):
    from _helpers import refused

    line = refused(capfd, "not a LeRobot dataset", "policy", "train", two_demos, "--out", tmp_path / "run",
                   "--steps", "2", "--val", tmp_path / "nothing")
    assert str(tmp_path / "nothing") in line
    assert not (tmp_path / "run").exists() and not (tmp_path / ".run.partial").exists()
    refused(capfd, "is the training dataset itself", "policy", "train", two_demos, "--out", tmp_path / "run",
            "--steps", "2", "--val", two_demos)
    assert not (tmp_path / "run").exists() and not (tmp_path / ".run.partial").exists()
    with pytest.raises(InputError, match="scored for Diffusion Policy, not pi0"):
        train_policy(two_demos, tmp_path / "pi0", PolicyTrainConfig(preset="pi0", steps=1), validation=two_demos)
