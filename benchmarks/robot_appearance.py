"""How well the rebuilt arm's colours match the camera where the source did not see that pose.

    .venv/bin/python benchmarks/robot_appearance.py [--task build_bridge] [--size 160]

Records one demo, learns the arm's colours from every 6th frame except held-out ones, then
renders the arm at each held-out frame's joints (as ``ControlVideo`` renders a moved arm:
camera-facing samples, discs sized by sample spacing) and compares with the recorded frame on
the pixels the model and the camera agree are the arm. Rules compared in the same run: one
mean colour per sample vs. the colour observed with the nearest normal direction (default).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

sys.path.insert(0, "tests")
from _helpers import psnr  # noqa: E402

from r2rdreamer.geometry.se3 import invert  # noqa: E402
from r2rdreamer.geometry.zbuffer import splat  # noqa: E402
from r2rdreamer.projection.video import facing  # noqa: E402
from r2rdreamer.robot.appearance import RobotAppearance  # noqa: E402
from r2rdreamer.robot.model import robot_model  # noqa: E402
from r2rdreamer.scene.lift import robot_mask  # noqa: E402
from r2rdreamer.sim.env import TabletopEnv  # noqa: E402
from r2rdreamer.sim.record import record_demo  # noqa: E402
from r2rdreamer.sim.tasks import make_task  # noqa: E402
from r2rdreamer.sim.world import DEFAULT_CAMERAS  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="build_bridge")
    ap.add_argument("--size", type=int, default=160, help="image width (height = 3/4)")
    args = ap.parse_args()
    size = (args.size, args.size * 3 // 4)
    task = make_task(args.task)
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size)
    rec = record_demo(env, task.sample_poses(np.random.default_rng(0)), "e", seed=0)
    ep = rec.episode
    cam = ep.cameras["front"]
    K, T = cam.K, cam.T_world_cam[0]
    panda = robot_model(ep.robot.description)
    frames = list(range(0, ep.num_frames, 6))
    held_out = set(frames[len(frames) // 3::4])
    rules = {"mean colour": RobotAppearance(panda.samples.colors, 1),
             "nearest normal direction": RobotAppearance(panda.samples.colors, 32)}
    q, g = ep.robot.joint_positions, ep.robot.gripper
    for t in frames:
        if t not in held_out:
            s = panda.surface_points(q[t], g[t])
            for a in rules.values():
                a.observe(s.points, cam.rgb[t], cam.depth[t], K, T, s.normals)
    print(f"{args.task} at {size[0]}x{size[1]}: {len(held_out)} held-out frames, arm seen in {len(frames) - len(held_out)}")
    for name, a in rules.items():
        values = []
        for t in sorted(held_out):
            s = panda.surface_points(q[t], g[t])
            keep = facing(s.points, s.normals, T[:3, 3])
            out = splat(s.points[keep], K, size, a.colors(s.normals)[keep], T_cam_points=invert(T),
                        spacing=panda.sample_spacing)
            arm = robot_mask(s.points, cam.depth[t], K, T) & out.hit
            values.append(psnr(out.rgb[arm], cam.rgb[t][arm]))
        print(f"  {name}: arm PSNR mean {np.mean(values):.1f} dB, worst frame {np.min(values):.1f} dB")
    rec.store.close()
    env.close()


if __name__ == "__main__":
    main()
