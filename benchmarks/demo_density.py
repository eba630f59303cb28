"""How densely do N workspace demos cover a task's held-out set? Per task and N, the distance from
each of the 32 held-out configurations to its nearest demo configuration (the largest x-y
distance of any one object, look-alikes matched by position; ``sim.coverage.nearest_demo_distance``),
printed as a median with its range. The demos are the placements `sim record --placement workspace
--seed SEED` draws for attempts 0..N-1 (a failed expert run, which recording skips, is counted
here), so no recording is needed.

With ``--cell SUMMARY --data DATASET`` it also sets a committed cell summary's per-trial outcomes
against the distances to that cell's own training demos (read from the dataset's simulator
provenance): success by distance, and the Spearman correlation of the first close's error with it.
Both must be of the task's current revision (the held-out set is the current one's).

    .venv/bin/python benchmarks/demo_density.py [--tasks pot_food,...] [--num 5,15,30,100] [--seed 0]
        [--cell docs/results/cells/SETTING/TASK_30.json --data OUT/data/128x128/TASK_workspace30]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from r2rdreamer.sim.coverage import dataset_placements, dataset_revision, nearest_demo_distance
from r2rdreamer.sim.record import demo_seed
from r2rdreamer.sim.tasks import TASKS, make_task


def cm(d: np.ndarray) -> str:
    return f"{np.median(d) * 100:.1f} cm ({d.min() * 100:.1f}-{d.max() * 100:.1f})"


def density(name: str, nums: list[int], seed: int) -> None:
    task = make_task(name)
    draws = [task.sample_poses(np.random.default_rng(demo_seed(seed, a, "workspace")), "workspace")
             for a in range(max(nums))]
    evaluation, groups = task.evaluation_set(), task.look_alikes()
    row = ", ".join(f"{n} demos {cm(nearest_demo_distance(evaluation, draws[:n], groups))}" for n in nums)
    print(f"{name:<13} held-out configuration to its nearest workspace demo: {row}", flush=True)


def trials(summary: Path, data: Path) -> None:
    from scipy.stats import mannwhitneyu, spearmanr

    cell = json.loads(summary.read_text())
    task = make_task(cell["task"])
    have = int(cell.get("extra", {}).get("task_revision", 1))
    recorded = dataset_revision(data)
    if have != task.revision or recorded != task.revision:
        raise SystemExit(f"{summary} (task revision {have}) and {data} (revision {recorded}): {task.name} is at "
                         f"revision {task.revision}, whose held-out set they were not judged on; run this at a commit "
                         "of their revision")
    demos = dataset_placements(data)
    d = nearest_demo_distance(task.evaluation_set(), demos, task.look_alikes())
    outcomes = sorted(cell["outcomes"], key=lambda o: o["index"])
    dist = np.array([d[o["index"]] for o in outcomes])
    won = np.array([bool(o["success"]) for o in outcomes])
    print(f"{cell['task']} {cell['cell']} ({summary.parent.name}): {won.sum()}/{len(won)} held out; "
          f"{len(demos)} training demos; nearest demo {cm(dist)}")
    if 0 < won.sum() < len(won):
        p = mannwhitneyu(dist[won], dist[~won]).pvalue
        print(f"  successes {np.median(dist[won]) * 100:.1f} cm, failures {np.median(dist[~won]) * 100:.1f} cm "
              f"from their nearest demo (Mann-Whitney p = {p:.3f})")
    err = np.array([np.nan if o.get("grasp_error_m") is None else o["grasp_error_m"] for o in outcomes])
    ok = ~np.isnan(err)
    if ok.sum() >= 3:
        r = spearmanr(dist[ok], err[ok])
        print(f"  first close's error against the nearest demo's distance: Spearman {r.statistic:.2f} "
              f"(p = {r.pvalue:.3f}, {ok.sum()} trials that closed)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--num", default="5,15,30,100")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cell", type=Path, help="a committed cell summary (JSON)")
    ap.add_argument("--data", type=Path, help="the cell's training dataset, with simulator provenance")
    args = ap.parse_args()
    if (args.cell is None) != (args.data is None):
        ap.error("--cell and --data go together")
    if args.cell:
        trials(args.cell, args.data)
        return
    nums = [int(n) for n in args.num.split(",")]
    for name in args.tasks.split(","):
        density(name, nums, args.seed)


if __name__ == "__main__":
    main()
