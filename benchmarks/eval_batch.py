"""Evaluation throughput per lockstep block size (``policy eval --batch``): seconds per trial
for the same held-out trials of a trained run, one process on one thread, so the figure is
what each ``--workers`` process does. Runs alternate between block sizes; medians with their
range, and each size's speed against the first size's (a block of one by default) in the same
run. Run it with the machine otherwise idle.

    .venv/bin/python benchmarks/eval_batch.py RUN [--trials 8] [--steps 48] [--batches 1,4,8] [--repeats 2]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--steps", type=int, default=48, help="control steps per trial")
    ap.add_argument("--batches", default="1,4,8")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    from r2rdreamer.policy.rollout import evaluate

    batches = [int(b) for b in args.batches.split(",")]
    seconds: dict[int, list[float]] = {b: [] for b in batches}
    sampler = None
    for _ in range(args.repeats):
        for b in batches:
            t0 = time.perf_counter()
            report = evaluate(args.run, trials=args.trials, videos=0, max_steps=args.steps, batch=b)
            seconds[b].append((time.perf_counter() - t0) / args.trials)
            sampler = report["sampler"]
    print(f"{args.run}: {args.trials} held-out trials x {args.steps} steps, sampler {sampler}, one thread, "
          f"{args.repeats} runs per block size (median, range; each includes loading the run once):\n")
    print(f"| --batch | s / trial | speed over --batch {batches[0]} |\n|---|---|---|")
    ref = statistics.median(seconds[batches[0]])
    for b in batches:
        s = seconds[b]
        print(f"| {b} | {statistics.median(s):.2f} ({min(s):.2f}-{max(s):.2f}) | {ref / statistics.median(s):.2f} |")


if __name__ == "__main__":
    main()
