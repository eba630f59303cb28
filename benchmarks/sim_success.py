"""Expert success per task: `sim record` N source demos, then `sim replay` them (the figure the
README quotes). Recording keeps only successful expert runs, so this also prints how many
expert attempts failed.

    .venv/bin/python benchmarks/sim_success.py [--episodes 20] [--size 64x48] [--placement source|workspace|evaluation]

``--placement workspace`` draws the objects anywhere in the task's workspace, as the Table 1
baselines' demos are drawn. ``--placement evaluation`` runs the expert from each of the task's 32
held-out configurations instead (in process, nothing recorded): a policy cannot be asked to
solve a configuration its expert fails.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from r2rdreamer.sim.tasks import TASKS

EXE = str(Path(sys.executable).with_name("r2rdreamer"))


def held_out(name: str) -> None:
    """Print how many of the task's held-out configurations its scripted expert solves (nothing
    rendered: only the judge's verdict is kept)."""
    import r2rdreamer.sim  # noqa: F401  (sets up MuJoCo rendering before mujoco loads)
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import expert_outcome
    from r2rdreamer.sim.tasks import make_task

    t0 = time.perf_counter()
    task = make_task(name)
    env = TabletopEnv(task, size=None)
    failed = []
    configs = task.evaluation_set()
    for i, poses in enumerate(configs):
        ok, reason = expert_outcome(env, poses)
        if not ok:
            failed.append(f"{i} ({reason})")
    env.close()
    failures = f"; failed: {', '.join(failed)}" if failed else ""
    print(f"{name:<13} expert success {len(configs) - len(failed)}/{len(configs)} from the held-out "
          f"configurations{failures} ({time.perf_counter() - t0:.0f} s)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--size", default="64x48", help="frame size of the recorded demos (--placement evaluation renders none)")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--placement", choices=("source", "workspace", "evaluation"), default="source")
    args = ap.parse_args()
    if args.placement == "evaluation":
        for task in args.tasks.split(","):
            held_out(task)
        return
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks.split(","):
            data, report = Path(tmp) / f"{task}.hdf5", Path(tmp) / f"{task}.json"
            t0 = time.perf_counter()
            rec = subprocess.run([EXE, "sim", "record", "--task", task, "--episodes", str(args.episodes), "--seed", "0",
                                  "--out", str(data), "--size", args.size, "--placement", args.placement, "--quiet"],
                                 capture_output=True, text=True, check=True)
            subprocess.run([EXE, "sim", "replay", str(data), "--out", str(report), "--quiet"], capture_output=True, check=True)
            summary = json.loads(report.read_text())
            skipped = int(rec.stdout.strip().rsplit(" ", 1)[-1])
            attempts = args.episodes + skipped
            print(f"{task:<13} expert success {args.episodes}/{attempts} = {args.episodes / attempts:.2f} on random "
                  f"{args.placement} placements; replay of the {summary['episodes']} recorded demos: success_rate "
                  f"{summary['success_rate']:.2f} ({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
