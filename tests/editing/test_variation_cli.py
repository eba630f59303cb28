"""Camera and robot-start variation, and the ``plan`` command."""

import json

import numpy as np

from r2rdreamer.cli import main
from r2rdreamer.editing.variation import look_at_point, perturb_camera, start_configuration
from r2rdreamer.geometry.camera import intrinsics_from_fovy, look_at, project, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.io import write_dataset
from r2rdreamer.geometry.camera import TargetCamera


def test_a_turned_camera_keeps_looking_at_the_same_table_point():
    K = intrinsics_from_fovy(45.0, 160, 120)
    T = look_at(np.array([1.2, 0.0, 0.8]), np.array([0.5, 0.0, 0.0]))
    cam = TargetCamera(K, T, (160, 120))
    target = look_at_point(T, 0.0)
    np.testing.assert_allclose(target, [0.5, 0.0, 0.0], atol=1e-9)
    for az, el in [(0.2, 0.0), (0.0, -0.1), (-0.3, 0.15)]:
        moved = perturb_camera(cam, az, el, np.zeros(3), 0.0)
        uv = project(K, transform_points(invert(moved.T_world_cam), target[None]))[0]
        np.testing.assert_allclose(uv, K[:2, 2], atol=1e-6)  # still at the principal point
        dist = np.linalg.norm(moved.T_world_cam[:3, 3] - target)
        assert np.isclose(dist, np.linalg.norm(T[:3, 3] - target))
        assert not np.allclose(moved.T_world_cam, T)
    shifted = perturb_camera(cam, 0.0, 0.0, np.array([0.0, 0.05, 0.0]), 0.0)
    np.testing.assert_allclose(shifted.T_world_cam[:3, 3] - T[:3, 3], [0, 0.05, 0], atol=1e-12)
    assert perturb_camera(cam, 0.0, 0.0, np.zeros(3), 0.0) is cam


def test_start_configuration_stays_inside_the_limits():
    q = start_configuration(np.zeros(3), np.array([0.5, -0.5, 0.1]), -0.2 * np.ones(3), 0.2 * np.ones(3))
    np.testing.assert_allclose(q, [0.2, -0.2, 0.1])


def test_plan_command_prints_the_parse_and_writes_plans(sim_demo, tmp_path, capsys):
    ep, _ = sim_demo
    src = tmp_path / "src"
    write_dataset(iter([ep]), src, "folder")
    out = tmp_path / "plans.json"
    assert main(["plan", str(src), "--num", "2", "--seed", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "black_box    white_box_a, white_box_b" in text and "plan 1:" in text
    plans = json.loads(out.read_text())["plans"]
    assert [p["augment_index"] for p in plans] == [0, 1]
    assert set(plans[0]["initial_transforms"]) == {"white_box_a", "white_box_b", "black_box"}
    place = [s for s in plans[0]["segments"] if s["kind"] == "place"]
    assert place[0]["group"] == place[1]["group"] == "white_box_b"  # tied by the later placement
    # existing output is kept; a bad config names its field
    assert main(["plan", str(src), "--num", "1", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("editing:\n  motion:\n    max_joint_step: fast\n")
    assert main(["plan", str(src), "--config", str(cfg)]) == 2
    assert "bad.yaml: editing.motion.max_joint_step: must be a number" in capsys.readouterr().err
    cfg.write_text("edting: {}\n")
    assert main(["plan", str(src), "--config", str(cfg)]) == 2
    assert "bad.yaml: unknown key 'edting'" in capsys.readouterr().err


def test_plan_command_says_why_a_source_yields_no_plan(sim_demo, tmp_path, capsys):
    ep, _ = sim_demo
    src = tmp_path / "src"
    write_dataset(iter([ep]), src, "folder")
    cfg = tmp_path / "far.yaml"
    cfg.write_text("editing:\n  sampling:\n    attempts: 2\n    placement_tries: 3\n"
                   "    objects: {default: {x: [2.0, 2.0], y: [0.0, 0.0]}}\n")
    assert main(["plan", str(src), "--num", "1", "--config", str(cfg)]) == 0
    text = capsys.readouterr().out
    assert "plan 0: none feasible in 2 candidates" in text
    assert "0 of 1 plans; why candidates were rejected, commonest first:" in text
    advice = text.split("commonest first:")[1].strip().splitlines()
    assert advice[0].strip().startswith("off_table: ") and "(6 candidates): " in advice[0]
    assert "editing.sampling" in advice[0]
    cfg.write_text("editing:\n  sampling:\n    regions: {pot: {x: [0.6, 0.3], y: [-0.3, 0.3]}}\n")
    assert main(["plan", str(src), "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {cfg}: editing.sampling.regions.pot: x: low 0.6 is above high 0.3"]
    cfg.write_text("editing:\n  sampling:\n    regions: {kettle: {x: [0.3, 0.6], y: [-0.3, 0.3]}}\n")
    assert main(["plan", str(src), "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "editing.sampling.regions.kettle: no object named 'kettle'" in err[0]
