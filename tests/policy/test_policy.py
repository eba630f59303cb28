"""``policy train`` + ``policy eval`` end to end on a tiny budget: lerobot's Diffusion Policy
trained for a few steps on one of our LeRobot datasets (read with lerobot's own dataset class),
then rolled out in the simulator on held-out configurations (success is not asserted)."""

import json

import numpy as np

from r2rdreamer.cli import main


def test_train_then_eval_in_the_simulator(dataset, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["policy", "train", str(dataset), "--out", str(run), "--steps", "3"]) == 0
    meta = json.loads((run / "run.json").read_text())
    assert meta["camera_key"] == "observation.images.front" and meta["image_hw"] == [64, 64]
    assert meta["task"] == "build_bridge" and meta["steps"] == 3
    assert meta["image_encoder"] is None  # one demo: no scenes to tell apart
    assert meta["action_spec"]["rotation"] == "axis_angle" and meta["policy_action_spec"]["rotation"] == "rot6d"
    config = json.loads((run / "policy" / "config.json").read_text())
    assert config["output_features"]["action"]["shape"] == [10]
    assert len((run / "log.jsonl").read_text().splitlines()) == 3 and (run / "loss.png").is_file()
    assert (run / "policy" / "model.safetensors").is_file()
    # the normaliser never stretches a range narrower than min_range (a top-down gripper's tilt)
    from safetensors.numpy import load_file

    norm = load_file(next((run / "policy").glob("policy_preprocessor_*normalizer*.safetensors")))
    for key in ("action", "observation.state"):
        assert np.all(norm[f"{key}.max"] - norm[f"{key}.min"] >= 0.01 - 1e-6)
    # what a protocol reports per cell: epochs over the dataset's frames, the final loss
    assert meta["episodes"] >= 1 and meta["frames"] >= meta["episodes"]
    assert meta["epochs"] == round(3 * 8 / meta["frames"], 2) and meta["final_loss"] > 0
    assert set(meta["source_configuration"]) == {"white_box_a", "white_box_b", "black_box"}
    capsys.readouterr()
    assert main(["policy", "eval", str(run), "--trials", "2", "--max-steps", "12", "--videos", "1"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["trials"] == 2
    report = json.loads((run / "eval" / "eval.json").read_text())
    assert report["sampler"] == {"type": "DDIM", "steps": 10}  # the cpu preset's own
    assert [t["index"] for t in report["per_trial"]] == [0, 1]
    assert all(t["steps"] <= 12 and isinstance(t["success"], bool) for t in report["per_trial"])
    grasps = report["first_grasp"]  # where each trial first closed the gripper, against the expert's first grasp
    assert grasps["trials"] == 2 and grasps["closed"] == sum(t["grasp_error_m"] is not None for t in report["per_trial"])
    objects = {"white_box_a", "white_box_b", "black_box"}
    for key in ("moved", "lifted"):  # per object: in how many trials it moved / was lifted
        assert set(report[key]) == objects
        assert report[key] == {o: sum(o in t[key] for t in report["per_trial"]) for o in objects}
    # the task's sub-goals, in its order: in how many trials each held at some check
    assert list(report["stages"]) == ["a white box beside the other", "black_box on both white boxes"]
    assert report["stages"] == {s: sum(s in t["stages"] for t in report["per_trial"]) for s in report["stages"]}
    assert (run / "eval" / "rollout_00.mp4").stat().st_size > 0
    # seeded, trial i by seed + i: three trials repeat the two of the first evaluation
    assert main(["policy", "eval", str(run), "--trials", "3", "--max-steps", "12", "--videos", "0", "--out",
                 str(tmp_path / "one")]) == 0
    one = json.loads((tmp_path / "one" / "eval.json").read_text())
    assert [t["index"] for t in one["per_trial"]] == [0, 1, 2] and one["per_trial"][:2] == report["per_trial"]
    # lockstep blocks of two trials, fixed by the trial indices: two processes (one thread each)
    # split the trials and give one process's report
    for name, workers, videos in (("b1", "1", "1"), ("b2", "2", "2")):
        assert main(["policy", "eval", str(run), "--trials", "3", "--max-steps", "12", "--videos", videos, "--batch",
                     "2", "--workers", workers, "--out", str(tmp_path / name)]) == 0
    b1, b2 = (json.loads((tmp_path / k / "eval.json").read_text()) for k in ("b1", "b2"))
    assert b1["batch"] == 2 and one["batch"] == 1 and b2["per_trial"] == b1["per_trial"]
    assert [t["index"] for t in b2["per_trial"]] == [0, 1, 2]
    assert sorted(p.name for p in (tmp_path / "b2").glob("*.mp4")) == ["rollout_00.mp4", "rollout_01.mp4"]
    assert report["configurations"] == "held-out"
    # the memorisation check: seeded rollouts from the training demo's own configuration
    assert main(["policy", "eval", str(run), "--at-source", "--trials", "2", "--max-steps", "12", "--videos", "0"]) == 0
    source = json.loads((run / "eval_source" / "eval.json").read_text())
    assert source["configurations"] == "source" and source["trials"] == 2


def test_policy_commands_refuse_bad_inputs(dataset, tmp_path, capsys):
    bad_config = tmp_path / "noise.yaml"
    bad_config.write_text("preset: cpu\nstate_noise: -1\n")
    for argv, message in [
        (["policy", "train", str(dataset), "--out", str(tmp_path / "r"), "--config", str(bad_config)],
         "noise.yaml: state_noise must be >= 0"),
        (["policy", "train", str(tmp_path), "--out", str(tmp_path / "r")], "not a LeRobot dataset"),
        (["policy", "train", str(dataset), "--out", str(tmp_path / "r"), "--preset", "huge"], "preset must be one of"),
        (["policy", "eval", str(tmp_path)], "not a policy run"),
        (["policy", "eval", str(tmp_path), "--trials", "40"], "must be in 1..32"),
        (["policy", "eval", str(tmp_path), "--workers", "0"], "--workers"),
        (["policy", "eval", str(tmp_path), "--batch", "0"], "--batch: must be >= 1"),
        (["policy", "eval", str(tmp_path), "--sampler", "euler:10"], "--sampler: must be KIND:STEPS"),
        (["policy", "eval", str(tmp_path), "--sampler", "DDIM:0"], "--sampler: must be KIND:STEPS"),
    ]:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
