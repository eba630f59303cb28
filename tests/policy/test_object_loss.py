"""The auxiliary object-position loss of ``policy train`` (``PolicyTrainConfig.object_loss``)."""

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from r2rdreamer.cli import main
from r2rdreamer.core.errors import InputError
from r2rdreamer.io.lerobot import SIDECAR
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.objects import ObjectHead, ObjectTargets, first_grasp, object_loss, object_targets
from r2rdreamer.policy.train import train_policy
from r2rdreamer.sim.coverage import dataset_placements
from r2rdreamer.sim.tasks import make_task

SMALL = {"down_dims": [16, 32, 64]}


def targets(grasp: list[int]) -> ObjectTargets:
    t = np.array([[1.0, -1.0], [0.5, 0.25]], np.float32)
    return ObjectTargets(("a",), t, np.zeros(2), np.ones(2), np.array(grasp))


def test_the_first_grasp_is_the_first_closing_frame_or_the_episodes_length():
    assert first_grasp(np.array([0.0, 0.2, 1.0, 1.0])) == 2
    assert first_grasp(np.array([0.0, 0.1, 0.4])) == 3


def test_the_loss_counts_only_the_frames_before_the_grasp():
    head = ObjectHead(2, 2)
    with torch.no_grad():
        head.linear.weight.copy_(torch.eye(2))
        head.linear.bias.zero_()
    t = targets([3, 10])
    # sample 0: episode 0 at frame 3 (frames 2, 3: only 2 is before its grasp at 3); sample 1: episode 1 at frame 0
    episode, frame = torch.tensor([0, 1]), torch.tensor([3, 0])
    right = torch.tensor([[1.0, -1.0], [9.0, 9.0], [0.5, 0.25], [0.5, 0.25]])  # the post-grasp frame is wrong
    assert object_loss(right, head, t, episode, frame, [-1, 0]).item() == pytest.approx(0.0)
    wrong = right.clone()
    wrong[2] += 1.0  # a counted frame off by 1 in both coordinates: mean over 3 frames x 2 values
    assert object_loss(wrong, head, t, episode, frame, [-1, 0]).item() == pytest.approx(2 / 6)


def test_no_counted_frame_gives_zero_with_a_gradient_path_and_a_bad_shape_is_refused():
    head = ObjectHead(2, 2)
    feats = torch.ones(2, 2, requires_grad=True)
    loss = object_loss(feats, head, targets([0, 0]), torch.tensor([0]), torch.tensor([5]), [-1, 0])
    assert loss.item() == 0.0
    loss.backward()
    with pytest.raises(ValueError, match="2 frames of 2 samples"):
        object_loss(feats, head, targets([0, 0]), torch.tensor([0, 1]), torch.tensor([5, 5]), [-1, 0])


def test_targets_are_the_standardised_initial_positions_labelled_by_y(two_demos):
    t = object_targets(two_demos)
    task = make_task("build_bridge")
    assert t.names == tuple(o.name for o in task.objects)
    xy = np.array([[v for n in t.names for v in task.by_position(p)[n][:2, 3]] for p in dataset_placements(two_demos)])
    assert np.allclose(t.targets * t.std + t.mean, xy, atol=1e-5)
    assert np.allclose(t.targets.mean(0), 0.0, atol=1e-5)
    assert ((t.grasp_frame > 0) & (t.grasp_frame < 200)).all()  # each scripted demo closes after a while


def test_a_dataset_without_simulator_provenance_is_refused(written):
    with pytest.raises(InputError, match="no simulator provenance"):
        object_targets(written["lerobot"])


def test_a_dataset_whose_actions_say_no_gripper_is_refused(two_demos, tmp_path):
    copy = tmp_path / "no_spec"
    shutil.copytree(two_demos, copy)
    sidecar = copy / SIDECAR
    doc = json.loads(sidecar.read_text())
    del doc["action_spec"]  # the reader then calls the actions unspecified: no known gripper column
    sidecar.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="no gripper column"):
        object_targets(copy)


def test_training_with_it_keeps_the_saved_policy_lerobots_and_reports_the_loss(two_demos, tmp_path):
    config = PolicyTrainConfig(steps=3, batch=8, seed=1, overrides=SMALL, object_loss=1.0)
    lines: list[str] = []
    run = train_policy(two_demos, tmp_path / "run", replace(config, save_every=3), log=lines.append)
    assert any(line.startswith("step 3: loss ") and ", object loss " in line for line in lines)
    meta = json.loads((run / "run.json").read_text())
    report = meta["object_loss"]
    assert report["weight"] == 1.0 and report["objects"] == ["white_box_a", "white_box_b", "black_box"]
    assert report["final_object_loss"] > 0 and np.isfinite(report["final_object_loss"])
    assert report["frames_before_grasp"] > 0
    weights = load_file(run / "policy" / "model.safetensors")
    assert not any("object_head" in k for k in weights)
    plain = train_policy(two_demos, tmp_path / "plain", PolicyTrainConfig(steps=3, batch=8, seed=1, overrides=SMALL),
                         log=lambda line: None)
    assert json.loads((plain / "run.json").read_text())["object_loss"] is None
    assert load_file(plain / "policy" / "model.safetensors").keys() == weights.keys()


def test_the_command_line_refuses_a_negative_weight_and_a_dataset_without_poses(written, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("object_loss: -1\n")
    assert main(["policy", "train", str(written["lerobot"]), "--out", str(tmp_path / "a"), "--config", str(bad)]) == 2
    assert "object_loss must be >= 0" in capsys.readouterr().err
    good = tmp_path / "good.yaml"
    good.write_text("object_loss: 1.0\nsteps: 2\n")
    assert main(["policy", "train", str(written["lerobot"]), "--out", str(tmp_path / "b"), "--config", str(good)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no simulator provenance" in err[0] and str(written["lerobot"]) in err[0]
    assert not (tmp_path / "b").exists() and not (tmp_path / ".b.partial").exists()
