"""Training throughput of the CPU Diffusion Policy per batch size: seconds per step and samples
per second, through ``policy train``'s own loop (lerobot's dataset, the frame cache, fused AdamW,
EMA) on a recorded demo. A cell's budget is samples seen (epochs x frames), so samples per second
is what decides how many epochs an hour buys. Runs alternate between batch sizes; medians with
their range. Run it with the machine otherwise idle.

    .venv/bin/python benchmarks/policy_throughput.py [--batches 8,16,32] [--steps 30] [--repeats 2]
        [--size 64x64] [--threads 1] [--variant long64]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

import torch

from _run import run


def main() -> None:
    from policy_presets import VARIANTS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", default="8,16,32")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--size", default="64x64")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variant", default="long64", help="a policy_presets.py variant (its model and sampler)")
    ap.add_argument("--task", default="build_bridge")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from r2rdreamer.policy.config import PolicyTrainConfig
    from r2rdreamer.policy.train import train_policy

    from _window import with_window

    settings = with_window({k: v for k, v in VARIANTS[args.variant].items() if k not in ("size", "steps")},
                           args.task, args.size)
    batches = [int(b) for b in args.batches.split(",")]
    seconds: dict[int, list[float]] = {b: [] for b in batches}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "src"
        run([], "sim", "record", "--task", args.task, "--episodes", "1", "--seed", "0", "--out", str(data),
            "--size", args.size, "--cameras", "front", "--quiet")
        for r in range(args.repeats):
            for b in batches:
                config = PolicyTrainConfig(**{**settings, "steps": args.steps, "batch": b, "save_every": 10**6})
                done = train_policy(data, Path(tmp) / f"run_{r}_{b}", config, log=lambda line: None)
                seconds[b].append(json.loads((done / "run.json").read_text())["seconds"] / args.steps)
    print(f"{args.variant} at {args.size}, {args.threads} thread(s), {args.steps} steps per run, "
          f"{args.repeats} runs per batch size (median, range):\n")
    print(f"| batch | s / step | samples / s | samples / s over batch {batches[0]}'s |\n|---|---|---|---|")
    ref = statistics.median(batches[0] / s for s in seconds[batches[0]])
    for b in batches:
        rates = [b / s for s in seconds[b]]
        print(f"| {b} | {statistics.median(seconds[b]):.3f} ({min(seconds[b]):.3f}-{max(seconds[b]):.3f}) | "
              f"{statistics.median(rates):.1f} ({min(rates):.1f}-{max(rates):.1f}) | "
              f"{statistics.median(rates) / ref:.2f} |")


if __name__ == "__main__":
    main()
