"""The identity check: lift a simulated source frame and project it back with no edit. The
control frame must reproduce the source RGB on non-hole pixels (this catches intrinsics, axes,
depth units and robot calibration errors all at once)."""

import numpy as np
from _helpers import psnr

from r2rdreamer.robot.appearance import observed_colors
from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_BASE_LINK, PANDA_EE_LINK, panda_urdf
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.projection.occlusion import backside_proxy
from r2rdreamer.projection.render import ROBOT, EditedObject, project_frame
from r2rdreamer.scene.lift import lift_frame, robot_mask
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS

SIZE = (160, 120)


def test_lift_and_project_back_reproduces_the_source_frame():
    task = make_task("pot_food")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], SIZE)
    env.reset(task.sample_poses(np.random.default_rng(0)))
    rgb, depth, labels = env.observe()["front"]
    cam = env.world.cameras["front"]
    K, T = cam.K(*SIZE), cam.T_world_cam
    panda = RobotModel(panda_urdf(), PANDA_BASE_LINK, PANDA_EE_LINK, PANDA_ARM_JOINTS)
    robot_pts, _, _ = panda.surface_points(env.joint_positions(), 0.0)
    robot = robot_mask(robot_pts, depth, K, T)
    lifted = lift_frame(rgb, depth, labels, K, T, robot)
    colors, seen = observed_colors(robot_pts, rgb, depth, K, T)
    eye = T[:3, 3]
    objects = {k: EditedObject(s.points, s.colors, backside_proxy(s.points, eye, 0.01)) for k, s in lifted.objects.items()}
    frame = project_frame(objects, robot_pts[seen], colors[seen], lifted.environment.points,
                          lifted.environment.colors, K, T, SIZE)
    keep = ~frame.holes & (frame.label != -1)
    value = psnr(frame.rgb[keep], rgb[keep])
    hole_fraction = frame.holes.mean()
    print(f"identity: PSNR {value:.1f} dB on {keep.mean():.1%} of pixels, holes {hole_fraction:.1%}")
    assert value >= 30.0
    assert hole_fraction < 0.1
    assert robot.sum() > 100 and (frame.label == ROBOT).sum() > 0.8 * robot.sum()
    for k in lifted.objects:
        assert ((frame.label == k) == (labels == k))[labels == k].mean() > 0.9
