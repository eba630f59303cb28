"""sim record -> sim replay through the CLI, per task, plus determinism and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from _helpers import TASK_STAGES, psnr

from r2rdreamer.cli import main
from r2rdreamer.io import open_dataset
from r2rdreamer.sim.coverage import dataset_revision
from r2rdreamer.sim.provenance import task_revision
from r2rdreamer.sim.tasks import make_task

SIZE = "64x48"


def _record(tmp_path, task: str, episodes: int, fmt: str = "hdf5"):
    out = tmp_path / f"{task}.hdf5" if fmt == "hdf5" else tmp_path / task
    assert main(["sim", "record", "--task", task, "--episodes", str(episodes), "--seed", "3", "--out", str(out),
                 "--size", SIZE, "--format", fmt, "--quiet"]) == 0
    return out


def _replay(path, report, *extra) -> dict:
    assert main(["sim", "replay", str(path), "--out", str(report), "--quiet", *extra]) == 0
    return json.loads(report.read_text())


@pytest.mark.parametrize("task", ["pot_food", "hang_cup", "build_bridge", "cover_object"])
def test_recorded_demos_replay_successfully(tmp_path, task):
    data = _record(tmp_path, task, 2)
    ep = open_dataset(data).episode(0)
    assert ep.robot.joint_positions.shape[1] == 7 and ep.action_spec.kind == "ee_pose_absolute"
    assert set(ep.provenance.extra["sim"]["initial_object_poses"]) == set(ep.object_names.values())
    assert task_revision(ep.provenance.extra) == make_task(task).revision  # a result names what it was judged on
    assert dataset_revision(data) == make_task(task).revision
    report = _replay(data, tmp_path / "report.json")
    assert report["episodes"] == 2 and report["success_rate"] == 1.0, report
    # the expert ends with every sub-goal of the task holding
    assert all(e["stages"] == TASK_STAGES[task] for e in report["per_episode"]), report
    assert report["stages"] == dict.fromkeys(TASK_STAGES[task], 2)


def test_replay_is_deterministic_and_renders_what_was_recorded(tmp_path):
    data = _record(tmp_path, "build_bridge", 1)
    r1 = _replay(data, tmp_path / "r1.json", "--render", str(tmp_path / "truth1"))
    r2 = _replay(data, tmp_path / "r2.json", "--render", str(tmp_path / "truth2"))
    assert r1 == r2
    src = open_dataset(data).episode(0).cameras["front"]
    t1 = open_dataset(tmp_path / "truth1").episode(0).cameras["front"]
    t2 = open_dataset(tmp_path / "truth2").episode(0).cameras["front"]
    for t in range(0, src.num_frames, 7):
        np.testing.assert_array_equal(t1.rgb[t], t2.rgb[t])
        np.testing.assert_array_equal(t1.mask(t), t2.mask(t))
        # the stored actions round-trip through axis-angle and IK stops within its 0.1 mm
        # tolerance, so the replayed arm may sit a fraction of a millimetre off the recording
        assert psnr(t1.rgb[t], src.rgb[t]) > 33.0
        assert (t1.mask(t) == src.mask(t)).mean() > 0.99


def test_replay_without_sim_provenance_is_a_clear_error(capfd, written):
    rc = main(["sim", "replay", str(written["lerobot"]), "--out", "/tmp/unused_report.json"])
    err = capfd.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "Traceback" not in err
    assert "has no simulator provenance" in err


def test_unknown_task_is_a_clear_error(capfd, tmp_path):
    rc = main(["sim", "record", "--task", "fold_laundry", "--out", str(tmp_path / "x")])
    err = capfd.readouterr().err.strip()
    assert rc == 2 and "unknown task 'fold_laundry'" in err
