"""Co-editing over many source demos, judged by the simulator (the figures the README quotes).

For each task: record N source demos (seeds ``seed .. seed + N - 1``, as
``sim record --seed S --episodes 1`` does), draw K edit plans from each and replay every plan's
actions in the simulator from the plan's edited initial object poses and robot start. Prints,
per task, the share of sources that produced all K plans, candidates per plan, rejections by
reason, and replay success; ``--placement workspace`` sets every object's placement region to
the task's workspace (the Table 1 setting) instead of the default ranges about the source pose.

    .venv/bin/python benchmarks/co_editing.py --sources 50 --plans 10 [--placement default|workspace]
        [--tasks pot_food,...] [--size 160x120] [--seed 0] [--out co_editing] [--workers 1]

Each source's outcome is one line of ``OUT/<placement>/<task>.jsonl``, written as soon as it
is done; a re-run skips sources already there (resumable), and the summary goes to
``OUT/<placement>/summary.json``.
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
from r2rdreamer.editing.diagnose import REASONS, advice
from r2rdreamer.editing.sampling import PlanFailure
from r2rdreamer.editing.session import plan_source
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demos
from r2rdreamer.sim.replay import Judge
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.workspace import workspace_config
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def run_source(env: TabletopEnv, judge: Judge, seed: int, plans: int, config: EditConfig, placement: str,
               workers: int) -> dict:
    """Record the source of ``seed``, plan ``plans`` co-edits and replay each."""
    task = env.task
    t0 = time.perf_counter()
    ep = next(record_demos(env, 1, seed))
    poses = {k: np.asarray(v) for k, v in ep.provenance.extra["sim"]["initial_object_poses"].items()}
    if placement == "workspace":
        config = workspace_config(config, task, poses)
    scene = SourceScene(ep, robot_model(ep.robot.description)).prepare(stride=4)
    t1 = time.perf_counter()
    results, _ = plan_source(scene, config, seed, 0, plans, workers)
    t2 = time.perf_counter()
    made = [p for p in results if not isinstance(p, PlanFailure)]
    rejections, details, failures = Counter(), Counter(), []
    for p in results:
        rejections.update(p.rejections)
        details.update(p.details)
    wins = 0
    for p in made:
        r = judge.replay_commands(task.name, p.initial_object_poses(poses), p.q_start, p.commands, p.gripper_action)
        wins += r.success
        if not r.success:
            failures.append([p.augment_index, r.reason])
    return {"seed": seed, "plans": len(made), "requested": plans, "successes": wins,
            "attempts": [p.attempts for p in made], "failed_plans": len(results) - len(made),
            "rejections": dict(rejections), "details": dict(details), "replay_failures": failures,
            "length_ratio": [p.num_frames / ep.num_frames for p in made], "source_frames": ep.num_frames,
            "seconds": {"record": t1 - t0, "plan": t2 - t1, "replay": time.perf_counter() - t2}}


def summarise(task: str, rows: list[dict]) -> dict:
    plans = sum(r["plans"] for r in rows)
    wins = sum(r["successes"] for r in rows)
    attempts = [a for r in rows for a in r["attempts"]]
    rejections, details = Counter(), Counter()
    for r in rows:
        rejections.update(r["rejections"])
        details.update(r["details"])
    complete = sum(r["plans"] == r["requested"] for r in rows)
    return {"task": task, "sources": len(rows), "sources_complete": complete,
            "sources_complete_share": complete / len(rows) if rows else 0.0,
            "plans": plans, "requested": sum(r["requested"] for r in rows), "successes": wins,
            "success_rate": wins / plans if plans else 0.0,
            "candidates_per_plan": {"median": float(np.median(attempts)), "max": int(max(attempts))} if attempts else None,
            "rejections": {k: rejections[k] for k in REASONS if rejections[k]},
            "advice": advice(details),
            "incomplete_sources": [r["seed"] for r in rows if r["plans"] < r["requested"]],
            "replay_failures": {str(r["seed"]): r["replay_failures"] for r in rows if r["replay_failures"]},
            "seconds": {k: float(sum(r["seconds"][k] for r in rows)) for k in ("record", "plan", "replay")}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sources", type=int, default=1)
    ap.add_argument("--plans", type=int, default=10)
    ap.add_argument("--placement", choices=("default", "workspace"), default="default")
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", type=Path, help="a YAML file holding the editing section's settings")
    ap.add_argument("--out", type=Path, default=Path("co_editing"))
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    config = EditConfig.from_dict(yaml.safe_load(args.config.read_text()) if args.config else {})
    folder = args.out / args.placement
    folder.mkdir(parents=True, exist_ok=True)
    summary = []
    for name in args.tasks.split(","):
        log = folder / f"{name}.jsonl"
        rows = list({r["seed"]: r for r in map(json.loads, log.read_text().splitlines())}.values()) \
            if log.exists() else []  # one row per source, should two runs have shared the log
        done = {r["seed"] for r in rows}
        env, judge = TabletopEnv(make_task(name), DEFAULT_CAMERAS[:1], size), Judge()
        for seed in range(args.seed, args.seed + args.sources):
            if seed in done:
                continue
            row = run_source(env, judge, seed, args.plans, config, args.placement, args.workers)
            rows.append(row)
            with log.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(f"{name} seed {seed}: {row['plans']}/{row['requested']} plans, {row['successes']} replay "
                  f"successes, candidates {row['attempts']}", flush=True)
        env.close()
        rows = [r for r in rows if args.seed <= r["seed"] < args.seed + args.sources]
        s = summarise(name, rows)
        summary.append(s)
        cpp = s["candidates_per_plan"]
        print(f"{name:<13} sources with all {args.plans} plans: {s['sources_complete']}/{s['sources']} "
              f"({s['sources_complete_share']:.2f}); replay success {s['successes']}/{s['plans']} = "
              f"{s['success_rate']:.3f}; candidates per plan median {cpp and cpp['median']} (max {cpp and cpp['max']}); "
              f"rejected: {s['rejections'] or 'none'}", flush=True)
        for line in s["advice"]:
            print(f"    {line}")
    (folder / "summary.json").write_text(json.dumps({"placement": args.placement, "plans_per_source": args.plans,
                                                     "size": args.size, "tasks": summary}, indent=1))


if __name__ == "__main__":
    main()
