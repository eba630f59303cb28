"""Augmented demos per hour and seconds per stage (the figure the README quotes), and peak
memory for a smaller and a larger number of augmented demos (it must not grow with N). Each
worker prepares the source once (lift, parse: ~15 s), so the rate grows with N toward the
per-demo cost; the larger N is the rate at scale.

Records one pot_food source demo (front camera, `--size`, about 150 frames), then runs
`augment --num N` (classical completion, `--out-size` output, `--workers`) in a fresh process
for each N, timing it and reading its peak RSS.

    .venv/bin/python benchmarks/augment_rate.py [--nums 4,48] [--size 640x480] [--out-size 256x256] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = str(Path(sys.executable).with_name("r2rdreamer"))
# runs the CLI in this interpreter and prints the process's own peak RSS (KiB) at the end
MEASURED = ("import resource, sys\nfrom r2rdreamer.cli import main\nrc = main(sys.argv[1:])\n"
            "print('MAXRSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(rc)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--nums", default="4,48")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--out-size", default="256x256")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--task", default="pot_food")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "source"
        subprocess.run([EXE, "sim", "record", "--task", args.task, "--episodes", "1", "--out", str(src), "--size",
                        args.size, "--cameras", "front", "--quiet"], check=True, capture_output=True)
        for n in (int(v) for v in args.nums.split(",")):
            out = Path(tmp) / f"aug{n}"
            t0 = time.perf_counter()
            run = subprocess.run([sys.executable, "-c", MEASURED, "augment", str(src), "--out", str(out), "--num", str(n),
                                  "--size", args.out_size, "--workers", str(args.workers), "--previews", "0", "--quiet"],
                                 capture_output=True, text=True)
            if run.returncode != 0:
                sys.exit(f"augment --num {n} failed ({run.returncode}):\n{run.stderr[-3000:]}")
            wall = time.perf_counter() - t0
            peak_mb = int(run.stdout.rsplit("MAXRSS", 1)[1]) / 1024
            report = json.loads((out / "augment_report.json").read_text())
            stages = ", ".join(f"{k} {v:.1f}" for k, v in report["seconds"].items())
            print(f"N={n}: {report['produced']} demos in {wall:.0f} s = {3600 * report['produced'] / wall:.0f} demos/h "
                  f"(target >= 600); peak RSS of the augment process {peak_mb:.0f} MB; seconds per stage: {stages}",
                  flush=True)


if __name__ == "__main__":
    main()
