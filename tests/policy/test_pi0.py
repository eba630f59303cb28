"""The pi0 data path: lerobot's PI0Policy (a tiny configuration of its own classes, random
weights) reads one of our LeRobot datasets through lerobot's dataset class and pi0's processors,
takes one optimisation step, saves, reloads and acts in the simulator."""

import json
import math
import re

import pytest
import torch

from r2rdreamer.cli import main
from r2rdreamer.io import open_dataset

from _tiny_pi0 import shrink_pi0, word_tokenizer


@pytest.fixture
def tiny(monkeypatch, dataset, tmp_path):
    shrink_pi0(monkeypatch)
    return word_tokenizer([open_dataset(dataset).episode(0).task], tmp_path / "tokenizer")


def test_pi0_reads_our_dataset_takes_a_step_and_acts(dataset, tiny, tmp_path, monkeypatch, capsys):
    from lerobot.policies.pi0.modeling_pi0 import PI0Policy
    from safetensors.torch import load_file
    from transformers import AutoTokenizer

    seen = {}
    forward = PI0Policy.forward

    def spy(self, batch, reduction="mean"):
        seen.update(batch=dict(batch), images=self._preprocess_images(batch)[0],
                    before=self.model.action_out_proj.weight.detach().clone(), policy=self)
        return forward(self, batch, reduction)

    monkeypatch.setattr(PI0Policy, "forward", spy)
    run = tmp_path / "run"
    assert main(["policy", "train", str(dataset), "--out", str(run), "--preset", "pi0", "--steps", "1",
                 "--tokenizer", str(tiny)]) == 0
    b, episode = seen["batch"], open_dataset(dataset).episode(0)
    n = b["observation.state"].shape[0]
    assert b["observation.images.front"].shape == (n, 3, 64, 64)
    assert seen["images"][0].shape == (n, 3, 224, 224)  # resized with padding, in SigLIP's [-1, 1]
    assert -1.0 <= float(seen["images"][0].min()) and float(seen["images"][0].max()) <= 1.0
    assert b["observation.state"].shape == (n, episode.robot.joint_positions.shape[1] + 1)  # joints + gripper
    # action chunking: 50 future actions, padded past the end of the (only) episode, in the rot6d layout
    assert b["action"].shape == (n, 50, 10) and b["action_is_pad"].shape == (n, 50)
    ends = (b["index"].reshape(-1, 1) + torch.arange(50)) >= episode.num_frames
    assert torch.equal(b["action_is_pad"].cpu(), ends)
    stats = seen["policy"].config, json.loads((run / "run.json").read_text())
    assert stats[1]["policy"] == "pi0" and stats[1]["policy_action_spec"]["rotation"] == "rot6d"
    # task -> prompt: the tokens decode to the episode's instruction
    tokens, mask = b["observation.language.tokens"], b["observation.language.attention_mask"].bool()
    assert tokens.shape == (n, 48)
    words = AutoTokenizer.from_pretrained(tiny).decode(tokens[0][mask[0]]).split()
    assert words == re.findall(r"\w+|[^\w\s]+", episode.task)
    # one optimisation step moved the weights, with a finite loss
    saved = load_file(run / "policy" / "model.safetensors")["model.action_out_proj.weight"]
    assert not torch.allclose(saved, seen["before"])
    assert math.isfinite(json.loads((run / "log.jsonl").read_text())["loss"])
    capsys.readouterr()
    assert main(["policy", "eval", str(run), "--trials", "1", "--max-steps", "3", "--videos", "0"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["trials"] == 1


def test_pi0_without_a_reachable_tokenizer_is_refused(dataset, tmp_path, capsys):
    for extra in ([], ["--tokenizer", str(tmp_path / "missing")]):
        assert main(["policy", "train", str(dataset), "--out", str(tmp_path / "r"), "--preset", "pi0",
                     "--steps", "1", *extra]) == 2
        assert "cannot load pi0's tokenizer" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_pi0_sees_the_image_crop_window(dataset, tiny, tmp_path, monkeypatch):
    from lerobot.policies.pi0.modeling_pi0 import PI0Policy

    seen = {}
    forward = PI0Policy.forward

    def spy(self, batch, reduction="mean"):
        seen["shape"] = tuple(batch["observation.images.front"].shape)
        return forward(self, batch, reduction)

    monkeypatch.setattr(PI0Policy, "forward", spy)
    config = tmp_path / "crop.yaml"
    config.write_text("preset: pi0\nimage_crop: [8, 4, 40, 56]\n")
    assert main(["policy", "train", str(dataset), "--out", str(tmp_path / "run"), "--config", str(config), "--steps",
                 "1", "--tokenizer", str(tiny)]) == 0
    assert seen["shape"][1:] == (3, 40, 56)
