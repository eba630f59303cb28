"""A simulated source frame prepared for projection: lifted objects with backside proxies, the
environment, and the robot rebuilt from its model and coloured from the frame (for tests and
benchmarks of the projection stage)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2rdreamer.projection.occlusion import backside_proxy
from r2rdreamer.projection.render import EditedObject, RobotPoints
from r2rdreamer.robot.appearance import observed_colors
from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_BASE_LINK, PANDA_EE_LINK, panda_urdf
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.scene.lift import LiftedFrame, lift_frame, robot_mask
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS, CameraSpec


@dataclass(frozen=True)
class SceneFrame:
    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    lifted: LiftedFrame
    objects: dict[int, EditedObject]  # unedited, with backside proxies
    robot: RobotPoints  # world frame: the samples the frame saw, in its colours


CLOSE_CAMERA = CameraSpec.looking_at("close", (0.95, 0.0, 0.62), (0.42, 0.0, 0.05))  # objects ~4x the pixels


def scene_frame(task_name: str, size: tuple[int, int], seed: int = 0, delta: float = 0.01,
                camera: CameraSpec = DEFAULT_CAMERAS[0]) -> SceneFrame:
    """The first frame of ``task_name`` at a seeded source placement, lifted, from ``camera``."""
    task = make_task(task_name)
    env = TabletopEnv(task, [camera], size)
    env.reset(task.sample_poses(np.random.default_rng(seed)))
    rgb, depth, labels = env.observe()[camera.name]
    cam = env.world.cameras[camera.name]
    K, T = cam.K(*size), cam.T_world_cam
    panda = RobotModel(panda_urdf(), PANDA_BASE_LINK, PANDA_EE_LINK, PANDA_ARM_JOINTS)
    robot_pts = panda.surface_points(env.joint_positions(), 0.0).points
    lifted = lift_frame(rgb, depth, labels, K, T, robot_mask(robot_pts, depth, K, T))
    colors, seen = observed_colors(robot_pts, rgb, depth, K, T)
    objects = {k: EditedObject(s.points, s.colors, backside_proxy(s.points, T[:3, 3], delta))
               for k, s in lifted.objects.items()}
    env.close()
    robot = RobotPoints(robot_pts[seen], colors[seen], np.ones(int(seen.sum()), bool))
    return SceneFrame(rgb, depth, labels, K, T, lifted, objects, robot)
