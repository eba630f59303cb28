"""Self-supervised training pairs on a recorded sim video: projection-consistent holes are
non-empty, temporally coherent and inside the objects' dilated footprints; drop holes take
the sampled share; pairs on disk load back."""

import json

import numpy as np

from r2rdreamer.completion.wan.pairs import PairConfig, _rigid, drop_holes, load_pair, projection_holes, write_pairs
from r2rdreamer.projection.occlusion import external_occlusion_ring
from r2rdreamer.scene.source import SourceScene


def test_projection_consistent_holes_are_coherent_and_on_the_objects(sim_demo):
    episode, panda = sim_demo
    scene = SourceScene(episode, panda)
    rng = np.random.default_rng(0)
    start = 10
    objects = scene.objects(start)
    transforms = {k: _rigid(rng, p.points.mean(axis=0), 0.08, 0.6) for k, p in objects.items()}
    masks = []
    for t in range(start, start + 9):
        holes = projection_holes(scene, t, transforms)
        labels = scene.camera.mask(t)
        allowed = np.zeros_like(holes)
        for k in transforms:
            allowed |= (labels == k) | external_occlusion_ring(labels == k, 0.1)
        assert holes.any(), t
        assert not (holes & ~allowed).any(), t  # mapped back onto the source objects
        masks.append(holes)
    ious = [(a & b).sum() / (a | b).sum() for a, b in zip(masks, masks[1:])]
    assert min(ious) > 0.5, ious  # one transform per clip: the holes move with the objects only


def test_drop_holes_take_the_sampled_share_of_each_object():
    labels = np.zeros((20, 30), np.uint16)
    labels[2:12, 3:13] = 1
    labels[5:15, 18:28] = 2
    holes = drop_holes(labels, {1: (np.array([1.0, 0.0]), 0.3), 2: (np.array([0.0, 1.0]), 0.5)})
    assert abs(holes[labels == 1].mean() - 0.3) <= 0.1 and abs(holes[labels == 2].mean() - 0.5) <= 0.1
    assert not holes[labels == 0].any()
    assert holes[2:12, 10:13].all() and not holes[2:12, 3:9].any()  # the part beyond the cut, along +u


def test_pairs_are_written_for_streaming_and_previewed(sim_demo, tmp_path):
    episode, panda = sim_demo
    config = PairConfig(frames=5, size=(32, 24))
    index = write_pairs([SourceScene(episode, panda)], tmp_path / "pairs", num=4, seed=3, config=config, previews=1)
    assert json.loads((tmp_path / "pairs" / "index.json").read_text()) == index
    assert {e["kind"] for e in index["pairs"]} <= {"projection", "drop"} and len(index["pairs"]) == 4
    pair = load_pair(tmp_path / "pairs", index["pairs"][0])
    assert pair["target"].shape == (5, 24, 32, 3) and pair["holes"].shape == (5, 24, 32)
    assert pair["holes"].any() and pair["prompt"] == episode.task
    assert (tmp_path / "pairs" / "previews" / "000000.mp4").stat().st_size > 0
    again = write_pairs([SourceScene(episode, panda)], tmp_path / "again", num=4, seed=3, config=config, previews=0)
    assert [e["start"] for e in again["pairs"]] == [e["start"] for e in index["pairs"]]  # seeded
