"""Does the augmentation cover the held-out set? Per task: plan N co-edits of the Table 1 source
demo with every object's placement region set to the task's workspace, and print the share of
the 32 held-out configurations whose every object pose lies inside the (x, y, yaw) range the
planned placements span (the placements a `1+aug` cell's augmented demos start from).
Look-alike objects are matched by position (``sim.coverage``).

    .venv/bin/python benchmarks/placement_coverage.py [--num 200] [--tasks pot_food,...] [--size 96x96] [--seed 0]
        [--json coverage.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import r2rdreamer.sim  # noqa: F401  (sets up MuJoCo rendering before mujoco loads)
from r2rdreamer.editing.config import EditConfig
from r2rdreamer.editing.sampling import PlanFailure
from r2rdreamer.editing.session import plan_source
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.coverage import coverage, covered_ranges
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demos
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.tasks.base import by_position
from r2rdreamer.sim.workspace import workspace_config
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def run_task(name: str, num: int, size: tuple[int, int], seed: int) -> dict:
    task = make_task(name)
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], size)
    ep = next(record_demos(env, 1, seed))  # the source of `sim record --seed SEED --episodes 1`
    env.close()
    poses = {k: np.asarray(v) for k, v in ep.provenance.extra["sim"]["initial_object_poses"].items()}
    config = workspace_config(EditConfig(), task, poses)
    t0 = time.perf_counter()
    scene = SourceScene(ep, robot_model(ep.robot.description)).prepare(stride=4)
    plans, _ = plan_source(scene, config, seed, 0, num)
    placements = [p.initial_object_poses(poses) for p in plans if not isinstance(p, PlanFailure)]
    evaluation, groups = task.evaluation_set(), task.look_alikes()
    ranges = covered_ranges(by_position(p, groups) for p in placements)
    return {"task": name, "plans": len(placements), "requested": num, "look_alikes": [list(g) for g in groups],
            "coverage": {str(n): coverage(evaluation, placements[:n], look_alikes=groups)
                         for n in (50, 100, 200, num) if n <= len(placements)},
            "ranges": {k: {"low": lo.round(4).tolist(), "high": hi.round(4).tolist(), "yaw_centre": round(c, 4)}
                       for k, (lo, hi, c) in ranges.items()},
            "seconds": round(time.perf_counter() - t0, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--num", type=int, default=200)
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--size", default="96x96")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    rows = []
    for name in args.tasks.split(","):
        row = run_task(name, args.num, size, args.seed)
        rows.append(row)
        cover = ", ".join(f"{n} placements {v:.2f}" for n, v in row["coverage"].items())
        print(f"{name:<13} {row['plans']}/{row['requested']} plans; coverage of the 32 held-out configurations: "
              f"{cover}; {row['seconds']:.0f} s", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
