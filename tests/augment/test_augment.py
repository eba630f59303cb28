"""``r2rdreamer augment`` end to end on a recorded sim demo: a LeRobot dataset LeRobot loads,
previews, the simulator's verdict, worker-count determinism, resuming, and refused inputs."""

import dataclasses
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from _helpers import data_hashes, kill_then_resume
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from r2rdreamer.cli import main
from r2rdreamer.completion.base import CompletionContext, NoCompletion, compose, feather_weights
from r2rdreamer.completion.classical import ClassicalCompletion
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.projection.render import ENVIRONMENT, ControlFrame
from r2rdreamer.augment.rundir import RunDir
from r2rdreamer.sim.replay import Judge


def test_augment_writes_a_lerobot_dataset_previews_and_a_report(run, source, sim_demo, tmp_path, monkeypatch, capsys):
    ep, _ = sim_demo
    ds = LeRobotDataset("local/aug", root=run / "dataset", video_backend="pyav")
    assert ds.num_episodes == 2
    item = ds[5]
    assert tuple(item["observation.images.front"].shape) == (3, 120, 160)
    assert item["task"] == ep.task and item["action"].shape == (7,)
    report = json.loads((run / "augment_report.json").read_text())
    assert report["requested"] == report["produced"] == 2 and report["attempts"] >= 2
    assert set(report["seconds"]) >= {"lift", "parse", "plan", "project", "complete", "write"}
    # the default config moves one of build_bridge's look-alike white boxes with no order rule
    assert [w for w in report["warnings"] if "look alike" in w] == [
        f"{source}: episode e: white_box_a and white_box_b look alike (colour and size): an edit that swaps their "
        "sides shows the other one moving; keep their order with editing.sampling.order: "
        "[{first: white_box_a, second: white_box_b, axis: y}]"]
    assert report["per_source"]["e"]["warnings"] == [report["warnings"][-1].split("episode e: ", 1)[1]]
    assert "<h3>Warnings</h3>" in (run / "report.html").read_text()
    assert (run / "previews" / "e_aug0000.mp4").stat().st_size > 0
    assert not (run / "previews" / "e_aug0001.mp4").exists()  # --previews 1
    assert (run / "previews" / "placements_e.png").is_file()
    assert not (run / ".staging").exists()
    # provenance: the plan and the edited initial poses the simulator replays from
    reader = open_dataset(run / "dataset")
    episodes = [reader.episode(i) for i in range(len(reader))]
    assert [e.episode_id for e in episodes] == ["e_aug0000", "e_aug0001"]
    judge = Judge()
    for e in episodes:
        assert e.provenance.source_episode == ep.episode_id
        assert e.provenance.extra["augment"]["seed"] == 1
        result, _, _ = judge.replay(e)
        assert result.success, result.reason
    # the same command again finds the finished run and writes nothing, nor asks for disk space
    before = data_hashes(run / "dataset")
    monkeypatch.setattr("r2rdreamer.augment.limits.shutil.disk_usage", lambda path: SimpleNamespace(free=0))
    assert main(["augment", str(source), "--out", str(run), "--num", "2", "--seed", "1", "--previews", "1",
                 "--quiet"]) == 0
    assert data_hashes(run / "dataset") == before
    assert main(["augment", str(source), "--out", str(tmp_path / "new"), "--num", "2", "--quiet"]) == 2
    assert "GB free" in capsys.readouterr().err and not (tmp_path / "new").exists()


def test_an_interrupted_run_resumes_without_duplicates(source, run, tmp_path, monkeypatch):
    out = tmp_path / "crash"
    commit = RunDir.commit
    calls = []

    def crash_after_first(self, episode, control=None):
        if calls:
            raise KeyboardInterrupt
        calls.append(episode.episode_id)
        commit(self, episode, control)

    monkeypatch.setattr(RunDir, "commit", crash_after_first)
    args = ["augment", str(source), "--out", str(out), "--num", "2", "--seed", "1", "--previews", "1", "--quiet"]
    assert main(args) == 130
    assert not (out / "dataset").exists() and RunDir(out, {}).staged_ids() == ["e_aug0000"]
    monkeypatch.setattr(RunDir, "commit", commit)
    assert main(args) == 0
    reader = open_dataset(out / "dataset")
    assert [reader.episode(i).episode_id for i in range(len(reader))] == ["e_aug0000",
                                                                          "e_aug0001"]
    assert data_hashes(out / "dataset") == data_hashes(run / "dataset")
    # the report and the placement map count the jobs the interrupted invocation finished too
    assert _counts(out) == _counts(run)
    assert (out / "previews" / "placements_e.png").read_bytes() == (run / "previews" / "placements_e.png").read_bytes()


def _counts(run: Path) -> dict:
    report = json.loads((run / "augment_report.json").read_text())
    return {k: report[k] for k in ("requested", "produced", "attempts", "rejections", "failed_plans", "episodes")}


def test_a_run_that_produces_nothing_exits_2_and_keeps_its_report(source, tmp_path, capsys):
    cfg = tmp_path / "far.yaml"  # every candidate 1.5 m away: nothing is feasible
    cfg.write_text("editing:\n  sampling:\n    attempts: 2\n    objects:\n      default: {x: [1.5, 1.6]}\n")
    out = tmp_path / "none"
    args = ["augment", str(source), "--out", str(out), "--num", "1", "--config", str(cfg), "--quiet"]
    said = []
    for _ in range(2):  # the finished run, asked again, says the same
        assert main(args) == 2
        *warnings, err = capsys.readouterr().err.strip().splitlines()
        assert "no feasible plan in 2 candidates" in err, err
        assert all(w.startswith("warning: ") for w in warnings), warnings  # the error is one line after them
        said.append(warnings)
        report = json.loads((out / "augment_report.json").read_text())
        assert report["produced"] == 0 and report["failed_plans"]["e"][0]["attempts"] == 2
        # the reasons per source, with their details and the setting to change
        per = report["per_source"]["e"]
        assert per["requested"] == 1 and per["produced"] == 0 and per["attempts"] == 2
        assert sum(per["details"].values()) == sum(per["rejections"].values()) > 0
        assert per["advice"] and per["advice"][0].split(":")[0] in per["rejections"]
        assert "commonest: " + report["advice"][0].split(" (")[0] in err
        assert not (out / "dataset").exists() and not (out / ".staging").exists()
    # the finished run repeats the source's warnings (build_bridge's look-alike boxes, no order rule)
    assert said[0] == said[1] and any("look alike" in w for w in said[0]), said


def test_two_workers_killed_twice_resume_to_the_bytes_of_one_worker(source, run, tmp_path):
    """With two worker processes, SIGKILL the whole process group (main process and workers)
    once an episode is staged, then the resumed run inside its final merge: the third run gives
    the bytes of one uninterrupted run in one process (``run``), so neither the worker count nor
    the kills change the data."""
    out = tmp_path / "killed"
    argv = ["augment", str(source), "--out", str(out), "--num", "2", "--seed", "1", "--previews", "1", "--workers",
            "2", "--quiet"]
    kill_then_resume(argv, out, ("staged", "merging"))
    reader = open_dataset(out / "dataset")
    assert [reader.episode(i).episode_id for i in range(len(reader))] == ["e_aug0000", "e_aug0001"]
    assert data_hashes(out / "dataset") == data_hashes(run / "dataset")
    assert not (out / ".staging").exists()


def test_bad_inputs_exit_2_and_write_nothing(source, sim_demo, tmp_path, capsys):
    ep, _ = sim_demo
    out = tmp_path / "out"

    def refused(args, message, src=source):
        assert main(["augment", str(src), "--out", str(out), "--quiet", *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()

    refused(["--num", "0"], "--num: must be at least 1")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("editing:\n  sampling:\n    atempts: 3\n")
    refused(["--config", str(cfg)], "c.yaml: editing.sampling: unknown key 'atempts'")
    refused(["--completion", "magic"], "unknown completion backend 'magic'")
    cam = ep.cameras["front"]
    no_masks = dataclasses.replace(ep, cameras={"front": dataclasses.replace(cam, masks=None)}, object_names={})
    write_dataset(iter([no_masks]), tmp_path / "nomask", "folder")
    refused([], "has no object masks", tmp_path / "nomask")
    still = np.array(ep.actions)
    still[:, -1] = 0.0
    open_gripper = dataclasses.replace(ep, actions=still, robot=dataclasses.replace(ep.robot, gripper=np.zeros(ep.num_frames)))
    write_dataset(iter([open_gripper]), tmp_path / "open", "folder")
    refused([], "the gripper never closes", tmp_path / "open")
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["augment", str(source), "--out", str(out), "--quiet"]) == 2
    assert "is not empty and holds no augment run" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_a_run_directory_of_another_run_is_refused(source, run, capsys):
    assert main(["augment", str(source), "--out", str(run), "--num", "3", "--seed", "1", "--quiet"]) == 2
    assert "holds the output of an augment run with other arguments" in capsys.readouterr().err


def _frame(rgb, unknown, label):
    return ControlFrame(rgb, rgb, unknown, np.ones(unknown.shape, np.float32), label)


def test_classical_completion_fills_from_background_then_time_then_inpainting():
    h, w = 20, 30
    rgb = np.full((h, w, 3), 100, np.uint8)
    unknown = np.zeros((h, w), bool)
    unknown[5:9, 5:9] = True  # environment hole, background known there
    unknown[12:15, 20:24] = True  # object hole: inpainted from its surroundings
    label = np.full((h, w), ENVIRONMENT, np.int32)
    label[10:18, 18:26] = 1
    control = rgb.copy()
    control[unknown] = 0
    background = np.full((h, w, 3), 30, np.uint8)
    known = np.ones((h, w), bool)
    ctx = CompletionContext("task", None, background, known)
    out = next(ClassicalCompletion(feather=0).complete([_frame(control, unknown, label)], ctx))
    assert (out[5:9, 5:9] == 30).all()  # background
    assert np.abs(out[12:15, 20:24].astype(int) - 100).max() <= 2  # inpainted from the object around it
    assert (out[~unknown] == 100).all()  # known pixels untouched
    # without a background, a pixel seen in an earlier frame keeps its last colour
    first, second = control.copy(), control.copy()
    first[5:9, 5:9] = 77
    unk1 = unknown.copy()
    unk1[5:9, 5:9] = False
    frames = [_frame(first, unk1, label), _frame(second, unknown, label)]
    out = list(ClassicalCompletion(feather=0).complete(frames, CompletionContext()))[1]
    assert (out[5:9, 5:9] == 77).all()
    black = next(NoCompletion().complete([_frame(control, unknown, label)], CompletionContext()))
    assert (black[unknown] == 0).all()


def test_composition_keeps_control_pixels_and_feathers_the_edge():
    unknown = np.zeros((9, 9), bool)
    unknown[:, 5:] = True
    w = feather_weights(unknown, 2)
    assert (w[:, 5:] == 1).all() and (w[:, :2] == 0).all() and 0 < w[0, 4] < 1 and w[0, 3] < w[0, 4]
    out = compose(np.zeros((9, 9, 3), np.uint8), unknown, np.full((9, 9, 3), 200, np.uint8), feather=0)
    assert (out[:, 5:] == 200).all() and (out[:, :5] == 0).all()


def test_score_compares_control_and_completion_with_ground_truth_renders(source, run, tmp_path, capsys):
    aug = tmp_path / "none"
    assert main(["augment", str(source), "--out", str(aug), "--num", "1", "--seed", "1", "--completion", "none",
                 "--save-control", "--previews", "0", "--quiet"]) == 0
    # the training dataset holds camera inputs only; the control video and the hole mask are apart,
    # the mask lossless (labels 0 / 1, no threshold of a decoded video)
    info = json.loads((aug / "dataset" / "meta" / "info.json").read_text())
    assert [k for k in info["features"] if info["features"][k]["dtype"] in ("video", "image")] == \
        ["observation.images.front"]
    ctl = open_dataset(aug / "control").episode(0).cameras["front"]
    labels = np.unique(np.concatenate([np.unique(ctl.mask(t)) for t in range(0, ctl.num_frames, 7)]))
    assert labels.tolist() == [0, 1]
    truth = tmp_path / "truth"
    assert main(["sim", "replay", str(aug / "dataset"), "--render", str(truth), "--out", str(tmp_path / "r.json"),
                 "--quiet"]) == 0
    out = tmp_path / "score.json"
    assert main(["score", str(aug / "dataset"), "--truth", str(truth), "--out", str(out)]) == 0
    o = json.loads(out.read_text())["overall"]
    assert o["control_known_psnr"] > 18.0  # the projection agrees with what the simulator shows
    assert o["completed_holes_psnr"] < o["control_known_psnr"]  # black holes are not the truth
    # the whole frame mixes both: its error is the pixel-weighted mean of the two regions'
    assert o["completed_holes_psnr"] < o["completed_frame_psnr"] < o["control_known_psnr"]
    assert 0.0 < o["hole_fraction"] < 0.2
    # a dataset without control streams cannot be scored
    assert main(["score", str(run / "dataset"), "--truth", str(truth), "--out", str(out)]) == 2
    assert "augment with --save-control" in capsys.readouterr().err


def test_config_dump_loads_back_as_the_defaults(tmp_path, capsys):
    from r2rdreamer.augment.config import RunConfig, load_run_config

    assert main(["config", "--dump"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("# r2rdreamer run config") and "# co-editing" in text
    path = tmp_path / "run.yaml"
    path.write_text(text)
    assert load_run_config(path) == RunConfig()


def test_augment_runs_the_learned_backend_from_a_checkpoint(source, tmp_path, capsys):
    from r2rdreamer.completion.wan.checkpoint import build, save

    save(build("small-cpu", overrides={"num_layers": 1, "num_attention_heads": 2, "attention_head_dim": 16,
                                       "ffn_dim": 32}), tmp_path / "ckpt")  # random weights: the path, not quality
    cfg = tmp_path / "wan.yaml"
    cfg.write_text("completion:\n  wan:\n    steps: 1\n")
    out = tmp_path / "wan"
    args = ["augment", str(source), "--out", str(out), "--num", "1", "--seed", "1", "--completion", "wan",
            "--config", str(cfg), "--previews", "0", "--quiet"]
    assert main(args) == 2
    assert "the wan backend needs a trained checkpoint" in capsys.readouterr().err and not out.exists()
    assert main(args + ["--completion-checkpoint", str(tmp_path / "nowhere")]) == 2
    assert "not a completion checkpoint" in capsys.readouterr().err and not out.exists()
    assert main(args + ["--completion-checkpoint", str(tmp_path / "ckpt")]) == 0
    episode = open_dataset(out / "dataset").episode(0)
    assert episode.provenance.extra["augment"]["completion"] == "wan"
    assert episode.cameras["front"].rgb[0].shape == (120, 160, 3)
