"""Datasets we write are ordinary LeRobot datasets for LeRobot's own loader."""

from __future__ import annotations

import json
import shutil

import numpy as np
import yaml
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from r2rdreamer.io import load_calibration, open_dataset
from r2rdreamer.io.summary import summarize

DOCUMENTED_KEYS = {
    "observation.images.front", "observation.depth.front", "observation.masks.front",
    "observation.state", "observation.ee_pose", "action", "task",
    "timestamp", "frame_index", "episode_index", "index", "task_index",
}


def test_lerobot_loads_our_dataset(written, episodes):
    ds = LeRobotDataset("local/ours", root=written["lerobot"], video_backend="pyav", depth_output_unit="m")
    assert ds.num_episodes == len(episodes) and len(ds) == sum(e.num_frames for e in episodes)
    item = ds[3]
    assert set(item) == DOCUMENTED_KEYS
    assert tuple(item["observation.images.front"].shape) == (3, 48, 64)
    assert tuple(item["observation.depth.front"].shape) == (1, 48, 64)
    assert item["task"] == episodes[0].task
    src_depth = episodes[0].cameras["front"].depth[3]
    np.testing.assert_allclose(item["observation.depth.front"].numpy()[0], src_depth, atol=0.5e-3 + 1e-6)
    np.testing.assert_allclose(item["action"].numpy(), episodes[0].actions[3], atol=1e-6)
    assert "observation.depth.front" in ds.meta.depth_keys
    info = json.loads((written["lerobot"] / "meta/info.json").read_text())
    assert info["features"]["observation.depth.front"]["info"]["is_depth_map"] is True


def test_dataset_without_sidecar_reads_with_calibration_file(written, episodes, tmp_path):
    root = tmp_path / "foreign"
    shutil.copytree(written["lerobot"], root)
    (root / "meta/r2rdreamer.json").unlink()

    bare = open_dataset(root)
    summary = summarize(bare, check_frames=False)
    assert not summary.cameras[0].calibrated
    assert "sidecar" in summary.extra and "MISSING" in "\n".join(summary.lines())
    assert bare.episode(0).action_spec.kind == "unspecified"

    cam = episodes[0].cameras["front"]
    calib = {
        "cameras": {"front": {"K": cam.K.tolist(), "T_world_cam": cam.T_world_cam[0].tolist()}},
        "action_spec": {"kind": "ee_pose_absolute", "rotation": "axis_angle"},
        "objects": {1: "red_cube", 2: "blue_box"},
        "lerobot": {"gripper_index": 0},
    }
    path = tmp_path / "calib.yaml"
    path.write_text(yaml.safe_dump(calib))
    ep = open_dataset(root, calibration=load_calibration(path)).episode(0)
    front = ep.cameras["front"]
    assert front.has_calibration
    np.testing.assert_allclose(front.K, cam.K)
    np.testing.assert_allclose(ep.robot.gripper, episodes[0].robot.gripper)
    assert ep.action_spec.kind == "ee_pose_absolute" and ep.object_names[1] == "red_cube"


def test_datasets_written_apart_merge_into_one_without_reencoding(episodes, tmp_path):
    from r2rdreamer.io import write_dataset
    from r2rdreamer.io.lerobot_merge import merge_lerobot

    parts = []
    for ep in episodes:
        parts.append(tmp_path / ep.episode_id)
        write_dataset(iter([ep]), parts[-1], "lerobot")
    assert merge_lerobot(parts, tmp_path / "merged") == len(episodes)
    ds = LeRobotDataset("local/merged", root=tmp_path / "merged", video_backend="pyav", depth_output_unit="m")
    assert ds.num_episodes == len(episodes) and len(ds) == sum(e.num_frames for e in episodes)
    merged = open_dataset(tmp_path / "merged")
    for i, ep in enumerate(episodes):
        got, alone = merged.episode(i), open_dataset(parts[i]).episode(0)
        assert got.episode_id == ep.episode_id and got.provenance == alone.provenance
        t = ep.num_frames - 1
        np.testing.assert_array_equal(got.cameras["front"].rgb[t], alone.cameras["front"].rgb[t])  # stream copied
        np.testing.assert_array_equal(got.cameras["front"].depth[t], alone.cameras["front"].depth[t])
        np.testing.assert_array_equal(got.cameras["front"].mask(t), alone.cameras["front"].mask(t))
        np.testing.assert_allclose(got.actions, ep.actions, atol=1e-6)
