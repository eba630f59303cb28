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

from r2rdreamer.geometry.camera import project, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.projection.render import ProjectionConfig, project_frame
from r2rdreamer.sim.scene_frame import scene_frame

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
    f = scene_frame("pot_food", SIZE)
    env, objects, K, T = f.lifted.environment, f.objects, f.K, f.T_world_cam
    n_points = len(env) + len(f.robot_points) + sum(len(o.points) for o in objects.values())
    config = ProjectionConfig()

    def ours():
        project_frame(objects, f.robot_points, f.robot_colors, env.points, env.colors, K, T, SIZE, config)

    T_cam_world = invert(T)
    all_cam = transform_points(T_cam_world, np.concatenate(
        [env.points, f.robot_points] + [o.points for o in objects.values()]))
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
