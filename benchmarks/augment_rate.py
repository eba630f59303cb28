"""Augmented demos per hour and seconds per stage (the figure the README quotes), and peak
memory for a smaller and a larger number of augmented demos (it must not grow with N). Each
worker prepares the source once (lift, parse: ~15 s), so the rate grows with N toward the
per-demo cost; the larger N is the rate at scale.

Records one pot_food source demo (front camera, `--size`, about 150 frames), then runs
`augment --num N` (classical completion, `--out-size` output, `--workers`) in a fresh process
for each N, timing it and reading its peak RSS.

With ``--ray``, each N also runs as ``augment --ray ADDRESS`` on a local Ray cluster of
``--workers`` nodes with one CPU each (Ray's ``cluster_utils.Cluster``, started here and ready
before the clock starts), right after the local run, and prints Ray's wall time over the
local one (the overhead; the target is within 1.15 at 48 demos). ``--repeats R`` runs each
pair R times, alternating, and prints the median ratio with its range. The peak RSS printed
for a Ray run is the driver's alone.

    .venv/bin/python benchmarks/augment_rate.py [--nums 4,48] [--size 640x480] [--out-size 256x256] [--workers 2]
        [--ray] [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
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
    ap.add_argument("--ray", action="store_true", help="also on a local Ray cluster of --workers one-CPU nodes")
    ap.add_argument("--repeats", type=int, default=1, help="runs of each (local, Ray) pair, alternating")
    args = ap.parse_args()
    cluster = start_cluster(args.workers) if args.ray else None
    try:
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / "source"
            subprocess.run([EXE, "sim", "record", "--task", args.task, "--episodes", "1", "--out", str(src), "--size",
                            args.size, "--cameras", "front", "--quiet"], check=True, capture_output=True)
            for n in (int(v) for v in args.nums.split(",")):
                ratios = []
                for r in range(args.repeats):
                    local = measure(src, Path(tmp) / f"aug{n}_{r}", n, args, ["--workers", str(args.workers)])
                    if cluster is not None:
                        on_ray = measure(src, Path(tmp) / f"ray{n}_{r}", n, args, ["--ray", cluster.address])
                        ratios.append(on_ray / local)
                        print(f"N={n}: Ray / local wall time {on_ray / local:.3f} (target <= 1.15 at 48)", flush=True)
                    shutil.rmtree(Path(tmp) / f"aug{n}_{r}")
                    shutil.rmtree(Path(tmp) / f"ray{n}_{r}", ignore_errors=True)
                if len(ratios) > 1:
                    print(f"N={n}: Ray / local median {statistics.median(ratios):.3f} over {len(ratios)} pairs "
                          f"(range {min(ratios):.3f}-{max(ratios):.3f})", flush=True)
    finally:
        if cluster is not None:
            cluster.shutdown()


def start_cluster(nodes: int):
    """A local Ray cluster of ``nodes`` one-CPU nodes, up before any timing."""
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    for _ in range(nodes - 1):
        cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    return cluster


def measure(src: Path, out: Path, n: int, args, where: list[str]) -> float:
    """Run ``augment --num n`` with ``where`` (workers or Ray) in a fresh process; print and
    return its wall time."""
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", MEASURED, "augment", str(src), "--out", str(out), "--num", str(n),
                          "--size", args.out_size, *where, "--previews", "0", "--quiet"],
                         capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"augment --num {n} {' '.join(where)} failed ({run.returncode}):\n{run.stderr[-3000:]}")
    wall = time.perf_counter() - t0
    peak_mb = int(run.stdout.rsplit("MAXRSS", 1)[1]) / 1024
    report = json.loads((out / "augment_report.json").read_text())
    stages = ", ".join(f"{k} {v:.1f}" for k, v in report["seconds"].items())
    label = "ray" if "--ray" in where else f"{args.workers} workers"
    print(f"N={n} ({label}): {report['produced']} demos in {wall:.0f} s = {3600 * report['produced'] / wall:.0f} "
          f"demos/h (target >= 600); peak RSS of the augment process {peak_mb:.0f} MB; seconds per stage: {stages}",
          flush=True)
    return wall


if __name__ == "__main__":
    main()
