"""One full control frame at 640x480 (objects + robot + environment, every occlusion operator)
on one core, against a straightforward reference in the same process.

    .venv/bin/python benchmarks/projection.py [--repeats 5]

The reference renders with numpy ``np.minimum.at`` and runs scipy's ConvexHull HPR on every
object's full point set; ours is ``project_frame``. The ratio (reference time / ours) is
printed last. Target: >= 60 control frames/s, i.e. >= 10x the reference.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import r2rdreamer.sim  # noqa: F401  (offscreen GL backend)
from r2rdreamer.geometry.camera import project, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.projection.occlusion import backside_proxy
from r2rdreamer.projection.render import EditedObject, ProjectionConfig, project_frame
from r2rdreamer.robot.appearance import observed_colors
from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_BASE_LINK, PANDA_EE_LINK, panda_urdf
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.scene.lift import lift_frame, robot_mask
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS

SIZE = (640, 480)


def reference_frame(points_cam: np.ndarray, K: np.ndarray, objects_cam: list[np.ndarray]) -> np.ndarray:
    from scipy.spatial import ConvexHull

    w, h = SIZE
    uv = np.rint(project(K, points_cam)).astype(int)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h) & (points_cam[:, 2] > 0)
    zbuf = np.full(w * h, np.inf)
    np.minimum.at(zbuf, uv[ok, 1] * w + uv[ok, 0], points_cam[ok, 2])
    for p in objects_cam:  # HPR per object on the full set
        norm = np.linalg.norm(p, axis=1, keepdims=True)
        flipped = p + 2 * (norm.max() * 100 - norm) * p / norm
        ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
    return zbuf


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    task = make_task("pot_food")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], SIZE)
    env.reset(task.sample_poses(np.random.default_rng(0)))
    rgb, depth, labels = env.observe()["front"]
    cam = env.world.cameras["front"]
    K, T = cam.K(*SIZE), cam.T_world_cam
    panda = RobotModel(panda_urdf(), PANDA_BASE_LINK, PANDA_EE_LINK, PANDA_ARM_JOINTS)
    robot_pts, _, _ = panda.surface_points(env.joint_positions(), 0.0)
    lifted = lift_frame(rgb, depth, labels, K, T, robot_mask(robot_pts, depth, K, T))
    colors, seen = observed_colors(robot_pts, rgb, depth, K, T)
    objects = {k: EditedObject(s.points, s.colors, backside_proxy(s.points, T[:3, 3], 0.01))
               for k, s in lifted.objects.items()}
    n_points = len(lifted.environment) + int(seen.sum()) + sum(len(o.points) for o in objects.values())
    config = ProjectionConfig()

    def ours():
        project_frame(objects, robot_pts[seen], colors[seen], lifted.environment.points, lifted.environment.colors,
                      K, T, SIZE, config)

    T_cam_world = invert(T)
    all_cam = transform_points(T_cam_world, np.concatenate(
        [lifted.environment.points, robot_pts[seen]] + [o.points for o in objects.values()]))
    objects_cam = [transform_points(T_cam_world, o.points) for o in objects.values()]

    def reference():
        reference_frame(all_cam, K, objects_cam)

    timings = {}
    for name, fn in (("reference", reference), ("ours", ours)):
        fn()
        t0 = time.perf_counter()
        for _ in range(args.repeats):
            fn()
        timings[name] = (time.perf_counter() - t0) / args.repeats
    print(f"{n_points} points ({len(objects)} objects, robot, environment), 640x480, 1 thread")
    print(f"reference (np.minimum.at z-buffer + full ConvexHull HPR): {1 / timings['reference']:.1f} frames/s")
    print(f"project_frame (all operators): {1 / timings['ours']:.1f} control frames/s (target >= 60)")
    print(f"ratio reference/ours: {timings['reference'] / timings['ours']:.2f} (target >= 10)")


if __name__ == "__main__":
    main()
