"""``r2rdreamer view``: a rerun recording of one augmented episode, read back with rerun's own
reader."""

import json

import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.io import open_dataset

rr = pytest.importorskip("rerun")


def _chunks(path):
    from rerun.chunk import RrdReader

    return list(RrdReader(str(path)).stream())


def test_view_records_the_episode_in_3d_over_time(run, tmp_path):
    out = tmp_path / "ep1.rrd"
    assert main(["view", str(run), "--episode", "1", "--out", str(out)]) == 0
    chunks = _chunks(out)
    entities = {c.entity_path for c in chunks}
    report = json.loads((run / "augment_report.json").read_text())
    objects = sorted(report["placements"]["e_aug0001"])
    expected = {"/world/arm", "/world/edited_ee", "/world/source_ee_path", "/world/edited_ee_path",
                "/world/source_camera", "/world/target_camera", "/images/control", "/images/holes",
                "/images/completed"} | {f"/world/{side}/{o}" for side in ("source", "edited") for o in objects}
    assert expected <= entities, expected - entities
    frames = open_dataset(run / "dataset").episode(1).num_frames
    rows = sum(c.num_rows for c in chunks if c.entity_path == "/images/completed")
    assert rows == frames and all("frame" in c.timeline_names for c in chunks if c.entity_path == "/world/arm")


def test_view_by_id_and_bad_inputs(run, tmp_path, capsys):
    assert main(["view", str(run), "--episode", "e_aug0000", "--out", str(tmp_path / "a.rrd")]) == 0
    assert (tmp_path / "a.rrd").stat().st_size > 0
    capsys.readouterr()
    for args, says in (([str(run), "--episode", "7"], "no episode '7' (the run has 2"),
                       ([str(tmp_path), "--episode", "0"], "is not an augment run")):
        assert main(["view", *args, "--out", str(tmp_path / "bad.rrd")]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "bad.rrd").exists()
    assert not np.any([p.name.startswith(".bad") for p in tmp_path.iterdir()])
