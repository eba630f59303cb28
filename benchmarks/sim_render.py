"""Simulator throughput: recording (physics + RGB + depth + segmentation, one camera) and replay.

    .venv/bin/python benchmarks/sim_render.py [--task build_bridge] [--episodes 2]

Prints frames/s per resolution for recording (after one untimed warm-up episode, which pays
for GL start-up and mesh upload) and control steps/s for replay without rendering.
Aim: recording >= 50 frames/s at 128x128 on this 2-core machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import r2rdreamer.sim  # noqa: F401  (offscreen GL backend)
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.expert import densify
from r2rdreamer.sim.record import record_demo, run_episode
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="build_bridge")
    ap.add_argument("--episodes", type=int, default=2)
    args = ap.parse_args()
    task = make_task(args.task)
    for size in ((128, 128), (640, 480)):
        env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size)
        record_demo(env, task.sample_poses(np.random.default_rng(99)), "warm-up", seed=99).store.close()
        frames, seconds = 0, 0.0
        for i in range(args.episodes):
            poses = task.sample_poses(np.random.default_rng(i))
            t0 = time.perf_counter()
            rec = record_demo(env, poses, f"e{i}", seed=i)
            seconds += time.perf_counter() - t0
            frames += rec.episode.num_frames
            rec.store.close()
        env.close()
        print(f"record {size[0]}x{size[1]} (RGB+depth+seg, 1 camera, physics): {frames / seconds:.1f} frames/s")
    env = TabletopEnv(task)
    steps, seconds = 0, 0.0
    for i in range(args.episodes):
        env.reset(task.sample_poses(np.random.default_rng(i)))
        commands, grippers = densify(env.T_world_ee(), 0.0, task.expert(env.object_poses(), env.T_world_ee()), task.fps)
        t0 = time.perf_counter()
        run_episode(env, commands, grippers, None)
        seconds += time.perf_counter() - t0
        steps += len(commands)
    print(f"replay (no rendering): {steps / seconds:.1f} control steps/s ({task.fps:g} Hz control, "
          f"{env.controller.substeps} physics steps each)")


if __name__ == "__main__":
    main()
