"""Co-editing judged by the simulator: per task, record one source demo, draw N edit plans and
replay each plan's actions in the sim from the plan's edited initial object poses and robot
start (the figure the README quotes).

    .venv/bin/python benchmarks/co_editing.py [--plans 50] [--size 320x240] [--tasks pot_food,...]
        [--workers 2] [--config editing.yaml] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np
import yaml

import r2rdreamer.sim  # noqa: F401  (sets up MuJoCo rendering before mujoco loads)
from r2rdreamer.editing.config import EditConfig
from r2rdreamer.editing.sampling import PlanFailure
from r2rdreamer.editing.session import plan_source
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demo
from r2rdreamer.sim.replay import Judge
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def run_task(name: str, plans: int, size: tuple[int, int], workers: int, config: EditConfig, seed: int) -> dict:
    task = make_task(name)
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size)
    poses = task.sample_poses(np.random.default_rng(seed))
    rec = record_demo(env, poses, "source", seed=seed)
    ep = rec.episode
    t0 = time.perf_counter()
    scene = SourceScene(ep, robot_model(ep.robot.description)).prepare(stride=4)
    results, source = plan_source(scene, config, seed, 0, plans, workers)
    t_plan = time.perf_counter() - t0
    rec.store.close()
    env.close()
    judge, wins, rejections, failures, lengths = Judge(), 0, Counter(), [], []
    t1 = time.perf_counter()
    made = [p for p in results if not isinstance(p, PlanFailure)]
    for p in results:
        rejections.update(p.rejections)
    for p in made:
        r = judge.replay_commands(name, p.initial_object_poses(poses), p.q_start, p.commands, p.gripper_action)
        wins += r.success
        lengths.append(p.num_frames / ep.num_frames)
        if not r.success:
            failures.append((p.augment_index, r.reason))
    t_replay = time.perf_counter() - t1
    attempts = sum(p.attempts for p in results)
    return {"task": name, "plans": len(made), "requested": plans, "successes": wins,
            "success_rate": wins / len(made) if made else 0.0, "attempts": attempts,
            "rejections": dict(sorted(rejections.items())), "failures": failures,
            "length_ratio": [float(np.min(lengths)), float(np.max(lengths))] if lengths else None,
            "source_frames": ep.num_frames, "plan_seconds": t_plan, "replay_seconds": t_replay}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plans", type=int, default=50)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    config = EditConfig.from_dict(yaml.safe_load(args.config.read_text()) if args.config else {})
    rows = []
    for name in args.tasks.split(","):
        row = run_task(name, args.plans, size, args.workers, config, args.seed)
        rows.append(row)
        print(f"{name:<13} {row['successes']}/{row['plans']} plans succeed in the sim (success_rate "
              f"{row['success_rate']:.2f}); {row['plans']} of {row['requested']} plans found in {row['attempts']} "
              f"candidates; rejected: {row['rejections'] or 'none'}; length {row['length_ratio']} x source "
              f"({row['source_frames']} frames); planning {row['plan_seconds']:.1f} s, replay {row['replay_seconds']:.1f} s",
              flush=True)
        for idx, reason in row["failures"]:
            print(f"    plan {idx}: {reason}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
