"""Calibration consistency across cameras: lift the front camera's depth to the world and
splat it into the side camera; where both see the same surface the depths agree."""

import numpy as np

from r2rdreamer.geometry.camera import depth_to_points, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import splat
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.tasks import make_task

SIZE = (160, 120)


def test_front_depth_reprojected_into_the_side_camera_matches_its_depth():
    task = make_task("pot_food")
    env = TabletopEnv(task, size=SIZE)
    env.reset(task.sample_poses(np.random.default_rng(0)))
    obs = env.observe()
    front, side = env.world.cameras["front"], env.world.cameras["side"]
    rgb_f, depth_f, labels_f = obs["front"]
    _, depth_s, labels_s = obs["side"]
    p_world, flat = depth_to_points(depth_f, front.K(*SIZE), front.T_world_cam)
    p_side = transform_points(invert(side.T_world_cam), p_world)
    out = splat(p_side, side.K(*SIZE), SIZE, rgb_f.reshape(-1, 3)[flat], labels_f.reshape(-1)[flat])
    both = out.hit & (depth_s > 0)
    assert both.mean() > 0.3
    err = np.abs(out.depth[both] - depth_s[both])
    # same surface seen from two calibrated cameras; what remains is rounding projections to
    # whole pixels (~3 mm of depth at this resolution, 4x less at 640x480)
    assert np.median(err) < 4e-3
    agree = np.abs(out.depth - depth_s) < 0.01
    lab = both & agree
    assert (out.label[lab] == labels_s[lab]).mean() > 0.95
