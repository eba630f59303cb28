"""A killed policy training resumes from its last checkpoint and ends with the weights an
uninterrupted run ends with: mid-epoch and at an epoch's end, EMA, cosine schedule and
state noise and the object loss included."""

import json
from dataclasses import replace

import pytest
import torch
from safetensors.torch import load_file

from r2rdreamer.cli import main
from r2rdreamer.core.errors import InputError
from r2rdreamer.policy import checkpoint
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.train import train_policy


SMALL = {"down_dims": [16, 32, 64]}  # a smaller UNet than the cpu preset's: the same code path, faster


class Killed(Exception):
    pass


def killed_at(step: int):
    """A progress log that kills the training when it reports ``step`` (its checkpoint is written)."""
    def log(line: str) -> None:
        if line.startswith(f"step {step}:"):
            raise Killed(line)
    return log


def frames(dataset) -> int:
    from r2rdreamer.io import open_dataset

    return open_dataset(dataset).episode(0).num_frames


def test_a_killed_training_resumes_to_the_uninterrupted_weights(dataset, tmp_path):
    # an epoch of 3 batches: checkpoints at step 2, 4 (mid-epoch) and 6 (an epoch's last batch)
    config = PolicyTrainConfig(steps=8, save_every=2, batch=frames(dataset) // 3, ema=0.99, lr_schedule="cosine",
                               warmup_steps=2, seed=5, overrides=SMALL, state_noise=0.1, object_loss=0.5)
    whole = train_policy(dataset, tmp_path / "whole", config, log=lambda line: None)

    run = tmp_path / "run"
    staging = tmp_path / ".run.partial"
    with pytest.raises(Killed):
        train_policy(dataset, run, config, log=killed_at(4))
    assert (staging / checkpoint.STATE_FILE).is_file() and not run.exists()
    lines: list[str] = []
    with pytest.raises(Killed):  # resumed mid-epoch at step 4, killed again after the epoch-end checkpoint at 6
        train_policy(dataset, run, config, log=lambda line: (lines.append(line), killed_at(6)(line)))
    assert lines[0].startswith("resuming at step 4 ")
    lines.clear()
    saved_s = torch.load(staging / checkpoint.STATE_FILE, weights_only=True)["progress"]["seconds"]
    train_policy(dataset, run, config, log=lines.append)  # resumed at the end of an epoch
    assert lines[0].startswith("resuming at step 6 ")
    meta = json.loads((run / "run.json").read_text())  # the time of the processes before counts too
    assert 0 < saved_s < meta["seconds"] and meta["resumed_at_step"] == 6
    assert json.loads((whole / "run.json").read_text())["resumed_at_step"] is None

    a, b = load_file(whole / "policy" / "model.safetensors"), load_file(run / "policy" / "model.safetensors")
    assert a.keys() == b.keys()
    differ = [k for k in a if not (a[k] == b[k]).all()]
    assert not differ, differ[:5]
    assert (run / "log.jsonl").read_text() == (whole / "log.jsonl").read_text()  # the same loss at every step
    assert not staging.exists() and not (run / checkpoint.STATE_FILE).exists()


def test_a_checkpoint_of_another_training_is_refused_and_kept(dataset, tmp_path, capsys):
    config = PolicyTrainConfig(steps=4, save_every=2, seed=5, overrides=SMALL)
    with pytest.raises(Killed):
        train_policy(dataset, tmp_path / "run", config, log=killed_at(2))
    state = tmp_path / ".run.partial" / checkpoint.STATE_FILE
    saved = state.read_bytes()
    with pytest.raises(InputError, match="checkpoint of another training"):
        train_policy(dataset, tmp_path / "run", replace(config, lr=1e-3), log=lambda line: None)
    # the command line: exit 2, one line naming the staging folder, the checkpoint untouched
    assert main(["policy", "train", str(dataset), "--out", str(tmp_path / "run"), "--steps", "6", "--seed", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and ".run.partial" in err and "another training" in err
    assert state.read_bytes() == saved
    state.write_bytes(saved[: len(saved) // 2])  # a truncated state is named, not a traceback
    with pytest.raises(InputError, match="unreadable training state"):
        train_policy(dataset, tmp_path / "run", config, log=lambda line: None)
