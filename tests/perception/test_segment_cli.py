"""``r2rdreamer segment``: a prompts file in, a dataset with masks out (which ``augment`` then
runs on), the pixel-grid first frame, the IoU report, and bad inputs (exit 2, nothing written)."""

import dataclasses
import json

import cv2
import numpy as np
import pytest
import yaml

from r2rdreamer.cli import main
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.perception.prompts import load_prompts


@pytest.fixture(scope="module")
def unmasked(sim_demo, tmp_path_factory):
    """The sim demo as a folder dataset without masks, and a prompts file of boxes."""
    episode, _ = sim_demo
    root = tmp_path_factory.mktemp("seg")
    write_dataset(iter([episode]), root / "truth", "folder")
    cam = episode.cameras["front"]
    stripped = dataclasses.replace(episode, cameras={"front": dataclasses.replace(cam, masks=None)}, object_names={})
    write_dataset(iter([stripped]), root / "src", "folder")
    m0 = cam.mask(0)
    objects = []
    for i, name in reversed(list(episode.object_names.items())):  # ids differ from the dataset's
        ys, xs = np.nonzero(m0 == i)
        objects.append({"name": name, "box": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1]})
    (root / "prompts.yaml").write_text(yaml.safe_dump({"objects": objects}))
    return root


def test_segment_writes_masks_that_augment_runs_on(unmasked, tmp_path, capsys):
    out = tmp_path / "masked"
    assert main(["segment", str(unmasked / "src"), "--prompts", str(unmasked / "prompts.yaml"), "--out", str(out),
                 "--preview", str(tmp_path / "prev"), "--quiet"]) == 0
    ep = open_dataset(out).episode(0)
    assert set(ep.object_names.values()) == {"white_box_a", "white_box_b", "black_box"}
    assert ep.cameras["front"].masks is not None and ep.cameras["front"].mask(0).max() == 3
    assert (tmp_path / "prev" / f"{ep.episode_id}.mp4").stat().st_size > 0
    assert not list(tmp_path.glob(".*segment*"))  # scratch removed
    assert main(["augment", str(out), "--out", str(tmp_path / "aug"), "--num", "1", "--quiet", "--previews", "0"]) == 0
    assert open_dataset(tmp_path / "aug" / "dataset").episode(0).num_frames > 0


def test_augment_segments_a_source_without_masks_given_a_prompts_file(unmasked, tmp_path):
    out = tmp_path / "run"
    assert main(["augment", str(unmasked / "src"), "--out", str(out), "--prompts", str(unmasked / "prompts.yaml"),
                 "--num", "1", "--quiet", "--previews", "0"]) == 0
    assert open_dataset(out / "dataset").episode(0).num_frames > 0
    assert not list(tmp_path.glob(".run.source-*"))  # the masked source is removed once the run is done
    assert main(["augment", str(unmasked / "src"), "--out", str(tmp_path / "bad"), "--prompts",
                 str(tmp_path / "none.yaml"), "--quiet"]) == 2
    assert not (tmp_path / "bad").exists()


def test_truth_report_matches_objects_by_name(unmasked, tmp_path, capsys):
    report = tmp_path / "iou.json"
    assert main(["segment", str(unmasked / "truth"), "--prompts", str(unmasked / "prompts.yaml"), "--truth",
                 "--report", str(report), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "white_box_a" in printed and "mean IoU over 1 episodes" in printed
    data = json.loads(report.read_text())
    assert data["mean"] >= 0.6  # box prompts (GrabCut) on 6x6-px boxes; a wrong id mapping gives ~0
    objects = data["episodes"]["e"]["objects"]
    assert objects["black_box"]["ranges"] and objects["black_box"]["mean"] > 0.5


def test_first_frame_has_a_pixel_grid(unmasked, tmp_path, capsys):
    png = tmp_path / "first.png"
    assert main(["segment", str(unmasked / "src"), "--first-frame", str(png)]) == 0
    image = cv2.imread(str(png))
    assert image.shape[0] > 120 and image.shape[1] > 160  # enlarged, with margins for the labels
    assert "160x120 px" in capsys.readouterr().out


def test_prompts_file_errors_name_the_entry(tmp_path):
    from r2rdreamer.core.errors import InputError

    bad = {
        "a.yaml": ("objects: [{box: [1, 2, 3, 4]}]", "objects\\[0\\]: each prompt needs a 'name'"),
        "b.yaml": ("objects: [{name: a, boxx: [1, 2, 3, 4]}]", "unknown key 'boxx'"),
        "c.yaml": ("objects: [{name: a, box: [1, 2, 3]}]", "c.yaml: objects\\[0\\].box: must have 4 entries"),
        "d.yaml": ("objects: [{name: a, points: [[1, x]]}]", "objects\\[0\\].points\\[0\\]\\[1\\]: must be a number"),
        "e.yaml": ("objects: [{name: a, mask: nothere.png}]", "cannot be read"),
        "f.yaml": ("objects: []", "no prompts"),
        "g.yaml": ("objekts: []", "unknown key 'objekts'"),
    }
    for name, (text, message) in bad.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(InputError, match=message):
            load_prompts(tmp_path / name)
    (tmp_path / "ok.yaml").write_text("objects: [{name: a, points: [[1, 2]], negative: [[5, 5]]}, {name: b, box: "
                                      "[0, 0, 4, 4], frame: 3}]\nepisodes: {e7: [{name: b, box: [1, 1, 3, 3]}]}\n")
    pf = load_prompts(tmp_path / "ok.yaml")
    assert [p.object_id for p in pf.objects] == [1, 2] and pf.objects[1].frame == 3
    assert pf.objects[0].labels.tolist() == [1, 0]
    assert pf.for_episode("e7")[0].object_id == 2 and pf.for_episode("other") == pf.objects


def test_segment_bad_inputs_exit_2_and_write_nothing(unmasked, tmp_path, capsys):
    src, prompts = str(unmasked / "src"), str(unmasked / "prompts.yaml")
    out = tmp_path / "o"
    cases = [
        (["segment", src, "--out", str(out)], "give --prompts"),
        (["segment", src, "--prompts", prompts], "give --out"),
        (["segment", src, "--prompts", prompts, "--truth"], "needs the source's own masks"),
        (["segment", src, "--out", str(out), "--backend", "given"], "has no masks to use"),
        (["segment", src, "--prompts", str(tmp_path / "none.yaml"), "--out", str(out)], "file not found"),
    ]
    for argv, message in cases:
        assert main(argv + ["--quiet"]) == 2, argv
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
    (tmp_path / "far.yaml").write_text("objects: [{name: a, box: [150, 100, 400, 300]}]")
    assert main(["segment", src, "--prompts", str(tmp_path / "far.yaml"), "--out", str(out), "--quiet"]) == 2
    assert "inside the 160x120 image" in capsys.readouterr().err and not out.exists()
