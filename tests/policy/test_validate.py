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


def killed_and_resumed(two_demos, dataset, tmp_path, config, at: int) -> tuple[Path, Path]:
    """An uninterrupted run with ``--val`` and one killed at its step-``at`` log line, then run
    again (resumed from that step's checkpoint); first checks that resuming without ``--val`` is
    refused."""
    whole = train_policy(two_demos, tmp_path / "whole", config, log=lambda line: None, validation=dataset)

    def kill(line: str) -> None:
        if line.startswith(f"step {at}:"):
            raise Killed(line)

    with pytest.raises(Killed):
        train_policy(two_demos, tmp_path / "run", config, log=kill, validation=dataset)
    refusal = "needs held-out demos" if config.patience or config.keep_best else "checkpoint of another training"
    with pytest.raises(InputError, match=refusal):  # resumed without it: another training (or a rule without data)
        train_policy(two_demos, tmp_path / "run", config, log=lambda line: None)
    return whole, train_policy(two_demos, tmp_path / "run", config, log=lambda line: None, validation=dataset)


def test_a_resumed_training_keeps_its_held_out_history(two_demos, dataset, tmp_path):
    config = PolicyTrainConfig(steps=4, save_every=2, batch=8, seed=5, overrides=SMALL)
    whole, run = killed_and_resumed(two_demos, dataset, tmp_path, config, at=2)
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


def test_the_best_held_out_score_is_tracked_kept_and_exhausted():
    from r2rdreamer.policy.validate import BestHeldOut

    best, w = BestHeldOut(patience=2, keep=True), torch.zeros(3)
    assert best.offer(2, 3.0, [w]) and best.step == 2
    w += 1  # the tracker holds a copy, not the live tensor
    assert best.offer(4, 1.0, [w]) and not best.offer(6, 1.0, [w + 5])  # a tie does not count as lower
    assert best.weights[0].tolist() == [1.0, 1.0, 1.0] and not best.exhausted
    assert not best.offer(8, 2.0, [w]) and best.exhausted and best.step == 4
    again = BestHeldOut(patience=2, keep=True)
    again.load(best.state())
    assert again.summary() == best.summary() == {"lowest_step": 4, "lowest_loss": 1.0, "patience": 2, "kept_step": 4}
    assert not BestHeldOut().exhausted and BestHeldOut(keep=False).summary()["kept_step"] is None


SCRIPTED = {2: 3.0, 4: 1.0, 6: 2.0, 8: 4.0, 10: 1.5, 12: 1.0}  # held-out loss per step: lowest at 4, later ties


def scripted(self, policy, pre, ema=None) -> float:
    return SCRIPTED[ema.step]


def test_patience_stops_and_keep_best_saves_the_lowest_scoring_weights(two_demos, dataset, tmp_path, monkeypatch):
    from safetensors.torch import load_file

    from r2rdreamer.policy.validate import HeldOutLoss

    monkeypatch.setattr(HeldOutLoss, "__call__", scripted)
    base = dict(save_every=2, batch=8, ema=0.99, seed=5, overrides=SMALL)
    lines: list[str] = []
    run = train_policy(two_demos, tmp_path / "best", PolicyTrainConfig(steps=12, patience=2, keep_best=True, **base),
                       log=lines.append, validation=dataset)
    meta = json.loads((run / "run.json").read_text())
    assert meta["steps"] == 8 and meta["validation"]["stopped_at"] == 8  # 6 and 8 did not lower step 4's
    assert meta["validation"]["kept_step"] == 4 and meta["validation"]["lowest_loss"] == 1.0
    assert [s for s, _ in meta["validation"]["losses"]] == [2, 4, 6, 8]
    assert "kept the weights of step 4 (held-out loss 1.0000)" in lines
    at4 = train_policy(two_demos, tmp_path / "at4", PolicyTrainConfig(steps=4, **base), log=lambda line: None)
    a, b = load_file(at4 / "policy" / "model.safetensors"), load_file(run / "policy" / "model.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)  # the EMA weights of step 4, as a run stopped there saves
    last = train_policy(two_demos, tmp_path / "last", PolicyTrainConfig(steps=12, patience=2, **base),
                        log=lambda line: None, validation=dataset)
    c = load_file(last / "policy" / "model.safetensors")
    assert not all(torch.equal(a[k], c[k]) for k in a)  # without keep_best: step 8's own


def test_a_resumed_training_keeps_its_lowest_held_out_weights(two_demos, dataset, tmp_path, monkeypatch):
    from safetensors.torch import load_file

    from r2rdreamer.policy.validate import HeldOutLoss

    monkeypatch.setattr(HeldOutLoss, "__call__", scripted)
    config = PolicyTrainConfig(steps=12, keep_best=True, save_every=2, batch=8, ema=0.99, seed=5,
                               overrides=SMALL)
    whole, run = killed_and_resumed(two_demos, dataset, tmp_path, config, at=6)
    a, b = load_file(whole / "policy" / "model.safetensors"), load_file(run / "policy" / "model.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)
    held = json.loads((run / "run.json").read_text())["validation"]
    assert held["stopped_at"] is None and held["kept_step"] == 4  # saved at step 6's checkpoint, kept over the kill


def test_a_stopping_rule_without_held_out_demos_exits_2_naming_it(two_demos, tmp_path, capfd):
    from _helpers import refused

    refused(capfd, "patience: needs held-out demos", "policy", "train", two_demos, "--out", tmp_path / "run",
            "--steps", "2", "--patience", "3")
    refused(capfd, "keep_best: needs held-out demos", "policy", "train", two_demos, "--out", tmp_path / "run",
            "--steps", "2", "--keep-best")
    assert not (tmp_path / "run").exists() and not (tmp_path / ".run.partial").exists()
    with pytest.raises(ValueError, match="patience must be an integer >= 0"):
        PolicyTrainConfig(patience=-1)


def test_the_stopping_rule_keys_a_checkpoint_only_when_set(tmp_path):
    """A checkpoint written before the rule existed (no such keys) still resumes; one with it set is another training."""
    from r2rdreamer.policy.checkpoint import training_key

    plain = json.loads(training_key(tmp_path, PolicyTrainConfig()))
    assert "patience" not in plain["config"] and "keep_best" not in plain["config"]
    assert json.loads(training_key(tmp_path, PolicyTrainConfig(patience=4)))["config"]["patience"] == 4
    assert training_key(tmp_path, PolicyTrainConfig(keep_best=True)) != training_key(tmp_path, PolicyTrainConfig())
