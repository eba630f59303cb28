"""LeRobot v2.1 export (the layout openpi and GR00T read), proven with lerobot's own v2.1 -> v3.0
converter: export, convert back, load with ``LeRobotDataset``, compare with the source."""

import json
import shutil

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from r2rdreamer.cli import main


def _load(root):
    return LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")


def _convert_back(v21, tmp_path):
    """lerobot's converter works in place: on a copy, named like a local repo."""
    from lerobot.scripts.convert_dataset_v21_to_v30 import convert_dataset

    root = tmp_path / "roundtrip"
    shutil.copytree(v21, root)
    convert_dataset(repo_id=f"local/{root.name}", root=str(root), push_to_hub=False)
    return root


def test_v21_export_converts_back_with_lerobot_to_the_same_frames_actions_and_tasks(written, tmp_path):
    src = written["lerobot"]  # two episodes with RGB, depth and masks
    v21 = tmp_path / "v21"
    assert main(["convert", str(src), str(v21), "--format", "lerobot-v2.1", "--rgb-only"]) == 0
    info = json.loads((v21 / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v2.1" and info["total_episodes"] == 2
    assert not [k for k in info["features"] if k.startswith(("observation.depth.", "observation.masks."))]
    assert len((v21 / "meta" / "episodes.jsonl").read_text().splitlines()) == 2
    for e in range(2):
        assert (v21 / f"data/chunk-000/episode_{e:06d}.parquet").is_file()
        assert (v21 / f"videos/chunk-000/observation.images.front/episode_{e:06d}.mp4").is_file()
    stats = [json.loads(x) for x in (v21 / "meta" / "episodes_stats.jsonl").read_text().splitlines()]
    assert set(stats[0]["stats"]["action"]) == {"min", "max", "mean", "std", "count"}

    back, ref = _load(_convert_back(v21, tmp_path)), _load(src)
    assert back.num_episodes == ref.num_episodes == 2 and back.num_frames == ref.num_frames
    assert back.meta.tasks.index.tolist() == ref.meta.tasks.index.tolist()
    for i in range(0, ref.num_frames, 7):
        a, b = back[i], ref[i]
        assert a["task"] == b["task"] and int(a["episode_index"]) == int(b["episode_index"])
        for key in ("action", "observation.state"):
            np.testing.assert_array_equal(a[key].numpy(), b[key].numpy())
        # the video packets were copied, not re-encoded: the same pixels
        np.testing.assert_array_equal(a["observation.images.front"].numpy(), b["observation.images.front"].numpy())


def test_v21_written_from_another_format_converts_back_with_the_same_actions_and_tasks(written, tmp_path):
    v21 = tmp_path / "from_hdf5"  # encoded once on the way, like any conversion to LeRobot
    assert main(["convert", str(written["hdf5"]), str(v21), "--format", "lerobot-v2.1", "--rgb-only"]) == 0
    back, ref = _load(_convert_back(v21, tmp_path)), _load(written["lerobot"])
    assert back.num_frames == ref.num_frames and back.meta.tasks.index.tolist() == ref.meta.tasks.index.tolist()
    for i in (0, ref.num_frames - 1):
        np.testing.assert_array_equal(back[i]["action"].numpy(), ref[i]["action"].numpy())
        assert back[i]["observation.images.front"].shape == ref[i]["observation.images.front"].shape


def test_v21_export_of_a_dataset_with_depth_needs_rgb_only_and_writes_nothing(written, tmp_path, capsys):
    dst = tmp_path / "v21"
    assert main(["convert", str(written["lerobot"]), str(dst), "--format", "lerobot-v2.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "has depth / mask streams (observation.depth." in err and "--rgb-only" in err
    assert len(err.splitlines()) == 1 and not dst.exists()


def test_rgb_only_leaves_out_depth_and_masks_in_any_format(written, tmp_path):
    from r2rdreamer.io import open_dataset

    dst = tmp_path / "rgb.hdf5"
    assert main(["convert", str(written["lerobot"]), str(dst), "--rgb-only"]) == 0
    cam = open_dataset(dst).episode(0).cameras["front"]
    ref = open_dataset(written["lerobot"]).episode(0).cameras["front"]
    assert cam.depth is None and cam.masks is None and ref.depth is not None
    np.testing.assert_array_equal(cam.rgb[3], ref.rgb[3])


def test_augment_writes_lerobot_v21(source, tmp_path):
    out = tmp_path / "run"
    assert main(["augment", str(source), "--out", str(out), "--num", "1", "--seed", "1", "--previews", "0",
                 "--format", "lerobot-v2.1", "--save-control", "--quiet"]) == 0
    info = json.loads((out / "dataset" / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v2.1" and info["total_episodes"] == 1
    back = _load(_convert_back(out / "dataset", tmp_path))
    assert back.num_episodes == 1 and back[0]["observation.images.front"].shape[0] == 3
    control = json.loads((out / "control" / "meta" / "info.json").read_text())  # the hole masks need v3.0
    assert control["codebase_version"] == "v3.0"
    assert json.loads((out / "augment_report.json").read_text())["format"] == "lerobot-v2.1"
