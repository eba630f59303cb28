"""``r2rdreamer calibrate``: the arm as the calibration object."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from r2rdreamer.cli import main
from r2rdreamer.io import load_calibration, open_dataset, write_dataset
from r2rdreamer.perception.calibrate import pose_difference

TASKS = ("pot_food", "hang_cup", "build_bridge", "cover_object")


@pytest.fixture(scope="module")
def miscalibrated(tmp_path_factory):
    """One short demo per task whose dataset states the front camera 2 cm / 2 degrees off."""
    root = tmp_path_factory.mktemp("miscalibrated")
    out = {}
    for i, task in enumerate(TASKS):
        path = root / task
        assert main(["sim", "record", "--task", task, "--episodes", "1", "--seed", str(40 + i), "--out", str(path),
                     "--size", "160x120", "--calibration-error", "0.02,2", "--quiet"]) == 0
        out[task] = path
    return out


@pytest.mark.parametrize("task", TASKS)
def test_calibrate_recovers_a_2cm_2degree_extrinsic_error(miscalibrated, task, tmp_path, capsys):
    src = miscalibrated[task]
    ep = open_dataset(src).episode(0)
    true = np.asarray(ep.provenance.extra["sim"]["true_T_world_cam"]["front"])
    assert pose_difference(ep.cameras["front"].T_world_cam[0], true) == pytest.approx((0.02, 2.0))
    calib = tmp_path / "calib.yaml"
    assert main(["calibrate", str(src), "--out", str(calib), "--frames", "12"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    before, after = (float(v) for v in line.split("residual ")[1].split(" mm; ")[0].split(" mm -> "))
    assert after < 0.2 * before
    fixed = open_dataset(src, calibration=load_calibration(calib)).episode(0).cameras["front"]
    dt, dr = pose_difference(fixed.T_world_cam[0], true)
    assert dt < 0.003 and dr < 0.3, (dt, dr)
    assert np.allclose(fixed.K, ep.cameras["front"].K)


def test_calibrate_focal_recovers_a_1_percent_focal_error_with_the_pose(tmp_path, capsys):
    src = tmp_path / "focal"
    assert main(["sim", "record", "--task", "pot_food", "--episodes", "1", "--seed", "40", "--out", str(src),
                 "--size", "160x120", "--calibration-error", "0.02,2,1", "--quiet"]) == 0
    ep = open_dataset(src).episode(0)
    sim = ep.provenance.extra["sim"]
    true = np.asarray(sim["true_T_world_cam"]["front"])
    f_true = 60.0 / np.tan(np.deg2rad(sim["true_fovy_deg"]["front"]) / 2)  # half the 120-pixel height
    assert abs(ep.cameras["front"].K[0, 0] / f_true - 1) == pytest.approx(0.01)
    calib = tmp_path / "calib.yaml"
    capsys.readouterr()
    assert main(["calibrate", str(src), "--out", str(calib), "--frames", "12", "--focal"]) == 0
    assert "focal " in capsys.readouterr().out
    fixed = open_dataset(src, calibration=load_calibration(calib)).episode(0).cameras["front"]
    assert abs(fixed.K[0, 0] / f_true - 1) < 0.002 and fixed.K[0, 0] == pytest.approx(fixed.K[1, 1] * ep.cameras[
        "front"].K[0, 0] / ep.cameras["front"].K[1, 1])
    assert np.allclose(fixed.K[:2, 2], ep.cameras["front"].K[:2, 2])  # the principal point is kept
    dt, dr = pose_difference(fixed.T_world_cam[0], true)
    assert dt < 0.003 and dr < 0.3, (dt, dr)


def test_augment_warns_when_the_arm_says_the_calibration_is_off(miscalibrated, tmp_path):
    from r2rdreamer.augment.api import calibration_warnings
    from r2rdreamer.augment.config import RunConfig

    for task in TASKS:  # a 2 cm / 2 degree error is flagged on every task
        notes = calibration_warnings(open_dataset(miscalibrated[task]).episode(0), RunConfig(), "SRC", None)
        assert len(notes) == 1 and "r2rdreamer calibrate SRC" in notes[0] and "cameras.front" in notes[0], task
    ep = open_dataset(miscalibrated["pot_food"]).episode(0)
    true = np.asarray(ep.provenance.extra["sim"]["true_T_world_cam"]["front"])
    right = dataclasses.replace(ep.cameras["front"], T_world_cam=np.repeat(true[None], ep.num_frames, axis=0))
    assert calibration_warnings(dataclasses.replace(ep, cameras={"front": right}), RunConfig(), "SRC", None) == []


def test_a_calibration_that_cannot_be_refined_exits_2_and_writes_nothing(miscalibrated, tmp_path, capsys):
    ep = open_dataset(miscalibrated["pot_food"]).episode(0)
    cam = ep.cameras["front"]
    flat = tmp_path / "no_depth"
    write_dataset(iter([dataclasses.replace(ep, cameras={"front": dataclasses.replace(cam, depth=None)})]), flat,
                  "folder")
    out = tmp_path / "calib.yaml"
    capsys.readouterr()
    assert main(["calibrate", str(flat), "--out", str(out)]) == 2
    assert "no camera has depth" in capsys.readouterr().err and not out.exists()
    away = tmp_path / "away.yaml"  # the stated camera looks away from the arm
    T = cam.T_world_cam[0].copy()
    T[:3, :3] = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    away.write_text(yaml.safe_dump({"cameras": {"front": {"T_world_cam": T.tolist()}}}))
    assert main(["calibrate", str(miscalibrated["pot_food"]), "--calibration", str(away), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "the arm is not in view enough to calibrate" in err and not out.exists()
