"""Lifting over a recorded demo: fused environment and robot appearance across frames."""


import numpy as np
import pytest

from r2rdreamer.core.errors import InputError
from r2rdreamer.robot.appearance import RobotAppearance
from r2rdreamer.scene.source import SourceScene


def test_source_scene_fuses_the_background_the_arm_hid_and_learns_the_arm(sim_demo):
    episode, panda = sim_demo
    source = SourceScene(episode, panda).prepare(stride=6)
    middle = source.frame(episode.num_frames // 2)
    assert len(source.background) > len(middle.lifted.environment)
    assert source.appearance.seen.mean() > 0.3  # the camera saw a good part of the arm over the demo
    assert middle.lifted.robot_mask.sum() > 100
    assert set(middle.lifted.objects) <= {1, 2, 3} and middle.lifted.objects


def test_source_scene_needs_calibration_and_depth(sim_demo):
    import dataclasses

    episode, panda = sim_demo
    cam = episode.cameras["front"]
    no_depth = dataclasses.replace(episode, cameras={"front": dataclasses.replace(cam, depth=None)})
    with pytest.raises(InputError, match="cameras.front: camera has no depth"):
        SourceScene(no_depth, panda)
    with pytest.raises(InputError, match="no camera 'wrist'"):
        SourceScene(episode, panda, camera="wrist")


def test_robot_appearance_means_observed_colours_and_falls_back_to_the_material():
    material = np.full((4, 3), 200, np.uint8)
    app = RobotAppearance(material)
    K = np.array([[10.0, 0, 4.5], [0, 10.0, 4.5], [0, 0, 1]])
    T = np.eye(4)
    pts = np.array([[0.0, 0.0, 1.0], [0.1, 0.1, 1.0], [0.0, 0.0, 2.0], [5.0, 5.0, 1.0]])  # 2: hidden, 3: off-image
    depth = np.ones((10, 10), np.float32)
    for value in (10, 30):
        app.observe(pts, np.full((10, 10, 3), value, np.uint8), depth, K, T)
    colors = app.colors()
    assert (colors[:2] == 20).all() and (colors[2:] == 200).all()
    assert app.seen.tolist() == [True, True, False, False]


def test_robot_appearance_takes_the_observation_facing_the_same_way():
    app = RobotAppearance(np.full((1, 3), 200, np.uint8), directions=32)
    K = np.array([[10.0, 0, 4.5], [0, 10.0, 4.5], [0, 0, 1]])
    pts, depth = np.array([[0.0, 0.0, 1.0]]), np.ones((10, 10), np.float32)
    up, side = np.array([[0.0, 0.0, 1.0]]), np.array([[-1.0, 0.0, 0.0]])
    app.observe(pts, np.full((10, 10, 3), 10, np.uint8), depth, K, np.eye(4), up)  # lit one way
    app.observe(pts, np.full((10, 10, 3), 100, np.uint8), depth, K, np.eye(4), side)  # another
    assert app.colors(up)[0, 0] == 10 and app.colors(side)[0, 0] == 100
    assert app.colors(np.array([[-0.9, 0.0, 0.3]]))[0, 0] == 100  # nearest direction wins
    assert app.colors()[0, 0] == 55  # no direction given: the mean of all observations


def test_cached_objects_equal_the_whole_frame_lift(sim_demo, tmp_path):
    from r2rdreamer.scene.cache import ObjectCache

    episode, panda = sim_demo
    cache = ObjectCache(tmp_path)
    source = SourceScene(episode, panda, cache=cache)
    for t in (0, episode.num_frames // 2):
        whole = source.frame(t).lifted.objects
        for attempt in range(2):  # lifted, then read back from the cache
            objects = source.objects(t)
            assert sorted(objects) == sorted(whole) and whole
            for k, s in whole.items():
                np.testing.assert_allclose(objects[k].points, s.points, atol=1e-12)
                np.testing.assert_array_equal(objects[k].colors, s.colors)
                np.testing.assert_array_equal(objects[k].pixels, s.pixels)
    assert len(list(cache.dir.iterdir())) == 2
    cache.close()
    assert not cache.dir.exists()


def test_robot_appearance_colours_of_a_subset_equal_the_full_colours(sim_demo):
    episode, panda = sim_demo
    source = SourceScene(episode, panda).prepare(stride=6)
    surface = panda.surface_points(episode.robot.joint_positions[10], 0.0)
    full = source.appearance.colors(surface.normals)
    index = np.arange(0, len(full), 7)
    np.testing.assert_array_equal(source.appearance.colors(surface.normals[index], index), full[index])
    np.testing.assert_array_equal(source.appearance.colors(None, index), source.appearance.colors()[index])
