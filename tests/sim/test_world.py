"""Camera conventions, IK and determinism of the simulated world."""

import numpy as np

from _helpers import TASK_STAGES

from r2rdreamer.geometry.camera import project
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.tasks.build_bridge import BuildBridge


def test_depth_and_labels_agree_with_calibration():
    """Unprojected table depth lies on z = 0; object tops project onto their labels at their
    depth; from every camera the recorder knows."""
    from r2rdreamer.sim.world import CAMERAS

    task = BuildBridge()
    env = TabletopEnv(task, CAMERAS, size=(160, 120))
    env.reset(task.sample_poses(np.random.default_rng(0)))
    for name, (rgb, depth, labels) in env.observe().items():
        cam = env.world.cameras[name]
        K, T = cam.K(160, 120), cam.T_world_cam
        v, u = np.nonzero((labels == 0) & (depth > 0))
        z = depth[v, u]
        p = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], 1) @ T[:3, :3].T + T[:3, 3]
        table = (p[:, 2] > -0.05) & (p[:, 2] < 0.02)
        assert table.mean() > 0.3 and np.median(np.abs(p[table, 2])) < 1e-4  # the low view sees much wall
        for obj in task.objects:
            top = env.object_pose(obj.name)[:3, 3] + [0, 0, 0.99 * obj.resting_z]
            p_cam = np.linalg.inv(T) @ np.r_[top, 1.0]
            uu, vv = np.round(project(K, p_cam[:3])).astype(int)
            assert labels[vv, uu] == obj.label
            assert abs(depth[vv, uu] - p_cam[2]) < 0.01
    env.close()


def test_ik_reaches_workspace_poses():
    task = BuildBridge()
    env = TabletopEnv(task)
    env.reset(task.sample_poses(np.random.default_rng(0)))
    rng = np.random.default_rng(1)
    T0 = env.T_world_ee()
    results = []
    for _ in range(50):
        T = T0.copy()
        T[:3, 3] = rng.uniform([0.3, -0.3, 0.03], [0.65, 0.3, 0.4])
        results.append(env.controller.ik(T, env.joint_positions()))
    assert sum(r.converged for r in results) >= 49
    assert max(r.pos_err for r in results if r.converged) < 1e-3


def test_evaluation_sets_are_fixed_and_held_out():
    for name in TASKS:
        task = make_task(name)
        a, b = task.evaluation_set(), task.evaluation_set()
        assert len(a) == 32
        assert all(np.array_equal(x[k], y[k]) for x, y in zip(a, b) for k in x)
        for poses in a:
            for obj in task.objects:
                assert not obj.source.contains(poses[obj.name][:2, 3]), (name, obj.name)


def test_no_sub_goal_holds_at_a_held_out_start():
    """The stage checks are not trivially true: on the first held-out configurations, before
    the arm moves, none of a task's sub-goals holds (each is shown to hold after the expert in
    tests/sim/test_record_replay.py)."""
    for name in TASKS:
        task = make_task(name)
        env = TabletopEnv(task)
        for poses in task.evaluation_set()[:3]:
            env.reset(poses)
            stages = env.stages()
            assert list(stages) == TASK_STAGES[name] and not any(stages.values()), (name, stages)
        env.close()


def test_two_pass_renderer_matches_mujoco_renderer():
    """Our colour + (segmentation, depth) passes give mujoco.Renderer's pixels exactly."""
    import mujoco

    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    task = make_task("cover_object")  # rigid objects and a cloth (flex) label
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size=(96, 72))
    env.reset(task.sample_poses(np.random.default_rng(0)))
    rgb, depth, labels = env.observe()["front"]
    ref = mujoco.Renderer(env.world.model, 72, 96)
    option = mujoco.MjvOption()
    option.geomgroup[:] = [1, 1, 1, 0, 1, 1]
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
        ref.scene.flags[flag] = False
    ref.update_scene(env.world.data, "front", option)
    np.testing.assert_array_equal(rgb, ref.render())
    ref.enable_depth_rendering()
    ref_depth = ref.render()
    ref.disable_depth_rendering()
    far = env.world.model.vis.map.zfar * env.world.model.stat.extent
    surface = ref_depth < 0.999 * far
    np.testing.assert_array_equal(depth[surface], ref_depth[surface])
    assert (depth[~surface] == 0).all()
    ref.enable_segmentation_rendering()
    seg = ref.render()
    expected = np.zeros_like(labels)
    geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    flex = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_FLEX)
    body_label = {env.body[o.name]: o.label for o in task.objects if o.cloth is None}
    geom_labels = np.array([body_label.get(int(b), 0) for b in env.world.model.geom_bodyid])
    expected[geom] = geom_labels[seg[..., 0][geom]]
    expected[flex] = task.object("cloth").label
    np.testing.assert_array_equal(labels, expected)
    assert set(np.unique(labels)) == {0, 1, 2, 3}
    ref.close()
    env.close()


def test_several_renderers_alive_or_freed_in_turn_keep_rendering():
    """GL contexts of closed or garbage-collected worlds must not break the ones in use."""
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    task = make_task("build_bridge")
    poses = task.sample_poses(np.random.default_rng(0))
    alive = []
    for size, close in (((64, 48), True), ((96, 72), False), ((80, 60), False)):
        env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size)
        env.reset(poses)
        _, depth, labels = env.observe()["front"]
        assert (depth > 0).mean() > 0.8 and set(np.unique(labels)) == {0, 1, 2, 3}
        if close:
            env.close()
        else:
            alive.append(env)
    del env
    alive.pop(0)  # garbage-collect one while another is still used
    _, depth, _ = alive[0].observe()["front"]
    assert (depth > 0).mean() > 0.8


def test_a_held_out_draw_never_falls_back_inside_the_source_region():
    """A task whose workspace is its source region has no held-out configuration: refused
    loudly instead of quietly drawing inside the source region."""
    import dataclasses

    import numpy as np
    import pytest

    from r2rdreamer.sim.tasks import make_task

    task = make_task("pot_food")
    objects = tuple(dataclasses.replace(o, workspace=o.source) if i == 0 else o for i, o in enumerate(task.objects))
    broken = dataclasses.replace(task, objects=objects)
    with pytest.raises(RuntimeError, match="no draw outside its source region"):
        broken.sample_poses(np.random.default_rng(0), "evaluation")
    assert broken.sample_poses(np.random.default_rng(0), "workspace")  # other placements still draw

