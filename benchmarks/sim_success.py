"""Expert success per task: `sim record` N source demos, then `sim replay` them (the figure the
README quotes). Recording keeps only successful expert runs, so this also prints how many
expert attempts failed.

    .venv/bin/python benchmarks/sim_success.py [--episodes 20] [--size 64x48] [--placement source|workspace]

``--placement workspace`` draws the objects anywhere in the task's workspace, as the Table 1
baselines' demos are drawn.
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--size", default="64x48")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--placement", choices=("source", "workspace"), default="source")
    args = ap.parse_args()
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
