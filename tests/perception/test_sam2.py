"""The SAM2 integration path with a randomly initialised tiny SAM2 built from the package's own
config (no checkpoint here): the masks are meaningless, but every call, shape, id mapping and
the frame order of forward and backward propagation are real."""

import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.frames import ArrayFrames
from r2rdreamer.perception import make_segmenter
from r2rdreamer.perception.base import ObjectPrompt
from r2rdreamer.perception.video import VideoInput

SMALL = ("++model.image_size=256", "++model.memory_attention.layer.self_attention.feat_sizes=[16,16]",
         "++model.memory_attention.layer.cross_attention.feat_sizes=[16,16]")


def test_two_objects_from_points_and_a_box_give_masks_of_the_right_shape_and_ids(sim_demo):
    episode, _ = sim_demo
    rgb = episode.cameras["front"].rgb
    video = VideoInput(ArrayFrames(np.stack([rgb[t] for t in range(5)])))
    seg = make_segmenter("sam2", checkpoint=None, config="sam2_hiera_t.yaml", device="cpu", overrides=SMALL,
                         random_weights=True)
    session = seg.start(video)
    seg.add_prompt(session, ObjectPrompt(4, "pot", 2, points=np.array([[40.0, 60.0], [90.0, 20.0]]),
                                         labels=np.array([1, 0])))
    seg.add_prompt(session, ObjectPrompt(9, "onion", 2, box=(100, 50, 140, 90)))
    frames = list(seg.propagate(session))
    assert [f.t for f in frames] == [0, 1, 2, 3, 4]  # backward from frame 2, then forward
    for f in frames:
        assert f.labels.shape == (120, 160) and f.labels.dtype == np.uint16
        assert set(np.unique(f.labels)) <= {0, 4, 9} and set(f.confidence) == {4, 9}
        assert all(0.0 <= c <= 1.0 for c in f.confidence.values())


def test_missing_checkpoint_and_unknown_config_are_clear_errors(tmp_path, sim_demo, capsys):
    with pytest.raises(InputError, match="SAM2 checkpoint not found"):
        make_segmenter("sam2", checkpoint=tmp_path / "sam2_hiera_tiny.pt")
    with pytest.raises(InputError, match="unknown SAM2 config 'sam3.yaml'"):
        make_segmenter("sam2", checkpoint=None, config="sam3.yaml", random_weights=True)
    from r2rdreamer.io import write_dataset

    write_dataset(iter([sim_demo[0]]), tmp_path / "src", "folder")
    prompts = tmp_path / "p.yaml"
    prompts.write_text("objects: [{name: a, box: [1, 1, 5, 5]}]")
    assert main(["segment", str(tmp_path / "src"), "--prompts", str(prompts), "--out", str(tmp_path / "o"), "--backend",
                 "sam2", "--sam2-checkpoint", str(tmp_path / "none.pt")]) == 2
    assert "SAM2 checkpoint not found" in capsys.readouterr().err and not (tmp_path / "o").exists()
