"""The robot model agrees with the simulator built from the same URDF, and IK is reliable."""

from __future__ import annotations

import numpy as np
import pytest

import r2rdreamer.sim  # noqa: F401  (offscreen GL backend before mujoco loads)
import mujoco

from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import splat
from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_BASE_LINK, PANDA_EE_LINK, panda_urdf
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.render import CameraRenderer
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS, HOME_Q


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(panda_urdf(), PANDA_BASE_LINK, PANDA_EE_LINK, PANDA_ARM_JOINTS)


def test_fk_matches_the_simulator(panda):
    task = make_task("build_bridge")
    env = TabletopEnv(task)
    m, d = env.world.model, env.world.data
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(panda.q_low, panda.q_high)
        grip = float(rng.uniform())
        d.qpos[env.world.arm_qpos] = q
        d.qpos[env.world.finger_qpos] = 0.04 * (1 - grip)
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(panda.T_base_ee(q), env.T_world_ee(), atol=1e-9)
        poses = panda.link_poses(q, grip)
        for name, T in zip(panda.sampled_links, poses):
            b = m.body(name).id
            np.testing.assert_allclose(T[:3, 3], d.xpos[b], atol=1e-9)
            np.testing.assert_allclose(T[:3, :3], d.xmat[b].reshape(3, 3), atol=1e-9)


def test_ik_reaches_random_reachable_poses(panda):
    rng = np.random.default_rng(1)
    results = []
    for _ in range(100):
        target = panda.T_base_ee(rng.uniform(panda.q_low, panda.q_high))
        results.append((target, panda.ik(target, HOME_Q, rng)))
    assert sum(r.success for _, r in results) >= 99
    for target, r in results:
        if r.success:  # a reported success really reaches the target
            reached = panda.T_base_ee(r.q)
            assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-3
            assert np.all(r.q >= panda.q_low - 1e-12) and np.all(r.q <= panda.q_high + 1e-12)


def test_ik_reports_failure_for_an_unreachable_pose(panda):
    target = panda.T_base_ee(HOME_Q)
    target[:3, 3] = [2.0, 0.0, 0.5]  # 2 m away: out of reach
    r = panda.ik(target, HOME_Q, np.random.default_rng(0), restarts=2)
    assert not r.success and r.pos_err > 0.5


def test_surface_samples_cover_the_arm_the_camera_sees(panda):
    """Posed samples splatted into the sim camera overlap the rendered arm (IoU)."""
    task = make_task("build_bridge")
    size = (160, 120)
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size)
    env.reset(task.sample_poses(np.random.default_rng(0)))
    m = env.world.model
    robot_geom = np.array([1 if int(b) in env.world.robot_bodies else 0 for b in m.geom_bodyid], np.uint16)
    renderer = CameraRenderer(env.world, "front", *size, robot_geom)
    _, _, robot_pixels = renderer.render()
    cam = env.world.cameras["front"]
    surface = panda.surface_points(env.joint_positions(), 0.0)
    points, colors = surface.points, surface.colors
    out = splat(transform_points(invert(cam.T_world_cam), points), cam.K(*size), size, colors)
    truth = robot_pixels == 1
    iou = (out.hit & truth).sum() / (out.hit | truth).sum()
    assert iou > 0.85, iou  # measured 0.90; the rest is silhouette rounding at 160x120
    renderer.close()


def test_bad_robot_description_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="robot URDF not found"):
        RobotModel(tmp_path / "none.urdf", "a", "b", ())
    with pytest.raises(InputError, match="no joint named 'elbow'"):
        RobotModel(panda_urdf(), PANDA_BASE_LINK, PANDA_EE_LINK, ("elbow",), num_samples=10)
    with pytest.raises(InputError, match="no link or frame named 'tool0'"):
        RobotModel(panda_urdf(), PANDA_BASE_LINK, "tool0", PANDA_ARM_JOINTS, num_samples=10)


def test_finger_samples_are_the_links_the_gripper_command_moves(panda):
    fingers = panda.finger_samples
    moved = {panda.sampled_links[k] for k in np.unique(panda.samples.link[fingers])}
    assert moved == {"panda_leftfinger", "panda_rightfinger"}
    assert 0 < fingers.sum() < 0.2 * len(fingers)
