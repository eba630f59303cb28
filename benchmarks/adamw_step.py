"""Seconds per AdamW step on Diffusion Policy's image encoder (a ResNet-18, 11.7 M parameters),
one CPU thread: PyTorch's per-tensor loop (its default for CPU parameters), ``foreach`` and the
fused kernel that ``policy train`` uses. Runs alternate; medians with their range.

    .venv/bin/python benchmarks/adamw_step.py [--repeats 6]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torchvision.models import resnet18


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=6)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = resnet18()
    for p in model.parameters():
        p.grad = torch.randn_like(p) * 1e-3
    settings = dict(lr=1e-4, betas=(0.95, 0.999), weight_decay=1e-6)
    kinds = {"loop": dict(foreach=False), "foreach": dict(foreach=True), "fused": dict(fused=True)}
    opts = {k: torch.optim.AdamW(model.parameters(), **settings, **kw) for k, kw in kinds.items()}
    times: dict[str, list[float]] = {k: [] for k in opts}
    for _ in range(args.repeats):
        for k, opt in opts.items():
            t0 = time.perf_counter()
            for _ in range(5):
                opt.step()
            times[k].append((time.perf_counter() - t0) / 5)
    loop = statistics.median(times["loop"])
    for k, v in times.items():
        m = statistics.median(v)
        print(f"{k:8s} {1000 * m:6.1f} ms a step (range {1000 * min(v):.1f}-{1000 * max(v):.1f}), "
              f"{loop / m:.1f}x the loop")


if __name__ == "__main__":
    main()
