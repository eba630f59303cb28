"""``r2rdreamer depth``: hole filling end to end, estimation end to end (the model's output
replaced by a scaled and shifted inverse of the simulator's depth, so the alignment's answer is
known), and its errors."""

import dataclasses
import hashlib

import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.core.frames import ArrayFrames
from r2rdreamer.io import open_dataset, write_dataset
from _helpers import tiny_depth_model


@pytest.fixture(scope="module")
def holed(sim_demo, tmp_path_factory):
    episode, _ = sim_demo
    cam = episode.cameras["front"]
    depth = np.stack([cam.depth[t] for t in range(episode.num_frames)])
    depth[:, 30:32, 40:42] = 0  # a sensor drop-out in every frame
    root = tmp_path_factory.mktemp("depth")
    write_dataset(iter([dataclasses.replace(episode, cameras={"front": dataclasses.replace(
        cam, depth=ArrayFrames(depth))})]), root / "src", "folder")
    return root


def test_fill_holes_writes_a_dataset_with_the_drop_outs_filled(holed, sim_demo):
    assert main(["depth", str(holed / "src"), "--out", str(holed / "filled"), "--fill-holes"]) == 0
    ep = open_dataset(holed / "filled").episode(0)
    truth = sim_demo[0].cameras["front"].depth
    for t in (0, 40):
        d = ep.cameras["front"].depth[t]
        assert (d[30:32, 40:42] > 0).all()
        assert np.abs(d[30:32, 40:42] - truth[t][30:32, 40:42]).max() < 0.02


def test_estimate_aligns_on_the_robot(holed, sim_demo, tmp_path, monkeypatch, capsys):
    from r2rdreamer.perception.depth import DepthEstimator

    tiny_depth_model(tmp_path / "da")
    episode = sim_demo[0]
    cam = episode.cameras["front"]
    truth = {hashlib.sha1(np.ascontiguousarray(cam.rgb[t]).tobytes()).hexdigest(): cam.depth[t]
             for t in range(episode.num_frames)}
    real = DepthEstimator.__call__

    def known(self, rgb):
        real(self, rgb)  # the model runs; its random output is replaced by a relative map with a known answer
        d = truth[hashlib.sha1(np.ascontiguousarray(rgb).tobytes()).hexdigest()]
        return (2.0 / np.where(d > 0, d, 10.0) + 0.5).astype(np.float32)

    monkeypatch.setattr(DepthEstimator, "__call__", known)
    out = tmp_path / "estimated"
    assert main(["depth", str(holed / "src"), "--out", str(out), "--estimate", str(tmp_path / "da"), "--device", "cpu",
                 "--report", str(tmp_path / "align.json")]) == 0
    assert "residual median" in capsys.readouterr().out
    d = open_dataset(out).episode(0).cameras["front"].depth[10]
    table = (cam.mask(10) == 0) & (cam.depth[10] > 0) & (cam.depth[10] < 3)
    assert np.median(np.abs(d - cam.depth[10])[table]) < 0.02
    assert (tmp_path / "align.json").stat().st_size > 0


def test_depth_command_errors(holed, tmp_path, capsys):
    src = str(holed / "src")
    for argv, message in [
        (["depth", src, "--out", str(tmp_path / "o")], "exactly one of --fill-holes and --estimate"),
        (["depth", src, "--out", str(tmp_path / "o"), "--estimate", str(tmp_path)], "not a depth-estimation model"),
        (["depth", src, "--out", str(holed / "src"), "--fill-holes"], "is inside the source dataset"),
    ]:
        assert main(argv) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
