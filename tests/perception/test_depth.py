"""Depth: bounded hole filling of measured depth, a monocular model through transformers'
classes (a tiny random Depth Anything saved to a local folder), and the robot-based metric
alignment of relative depth."""

import numpy as np
import pytest

from r2rdreamer.core.errors import InputError
from r2rdreamer.perception.depth import DepthEstimator, align_to_robot, fill_holes
from r2rdreamer.perception.video import VideoInput
from _helpers import tiny_depth_model


def _table(episode, t):
    cam = episode.cameras["front"]
    depth, mask = cam.depth[t], cam.mask(t)
    return depth, (mask == 0) & (depth > 0)


@pytest.mark.parametrize("space", ["depth", "disparity"])
def test_robot_alignment_recovers_metric_depth_on_the_table(sim_demo, space):
    episode, robot = sim_demo
    video = VideoInput.from_episode(episode, robot=robot)
    rng = np.random.default_rng(0)
    for t in (0, episode.num_frames // 2):
        depth, table = _table(episode, t)
        table &= ~video.robot_pixels(t)
        truth = np.where(depth > 0, depth, 1.0)
        base = truth if space == "depth" else 1.0 / truth
        noise = rng.normal(0, 0.005, base.shape)  # 0.5 % per pixel: ~7 mm at the table
        relative = 0.37 * base * (1 + noise) + 0.8  # scaled, shifted, noisy
        fit = align_to_robot(relative, video.robot_depth(t), space)
        error = np.abs(fit.apply(relative) - depth)[table]
        assert np.median(error) < 0.02, (t, np.median(error))
        assert fit.residual_m < 0.05 and fit.pixels >= 50


def test_too_few_robot_pixels_is_a_clear_error():
    with pytest.raises(InputError, match="too few to align"):
        align_to_robot(np.ones((10, 10)), np.zeros((10, 10)))


def test_small_holes_are_filled_and_large_ones_left(sim_demo):
    episode, _ = sim_demo
    depth, _ = _table(episode, 0)
    holed = depth.copy()
    rng = np.random.default_rng(1)
    spots = [(int(y), int(x)) for y, x in zip(rng.integers(5, 110, 12), rng.integers(5, 150, 12))
             if not (56 <= y <= 102 and 6 <= x <= 52) and (depth[y - 2:y + 4, x - 2:x + 4] > 0).all()]
    assert len(spots) >= 6
    for y, x in spots:
        holed[y:y + 2, x:x + 2] = 0
    holed[60:100, 10:50] = 0  # 1600 px: a real gap, not a drop-out
    filled, was = fill_holes(holed, max_area=20)
    spot = np.zeros(depth.shape, bool)
    for y, x in spots:
        spot[y:y + 2, x:x + 2] = True
    spot &= depth > 0
    assert was[spot].all() and np.median(np.abs(filled - depth)[spot]) < 0.01
    assert (filled[60:100, 10:50] == 0).all() and not was[60:100, 10:50].any()
    assert (filled[~was] == holed[~was]).all()


def test_a_depth_model_from_a_local_folder(tmp_path):
    tiny_depth_model(tmp_path / "da")
    out = DepthEstimator(tmp_path / "da", device="cpu")(np.zeros((48, 64, 3), np.uint8))
    assert out.shape == (48, 64) and out.dtype == np.float32 and np.isfinite(out).all()
    with pytest.raises(InputError, match="not a depth-estimation model folder"):
        DepthEstimator(tmp_path)
