"""What the learned completion costs on this machine: one DiT forward and one training step of a
completion preset per clip size, and what they come to for an augmented dataset.

For each ``--sizes`` entry (the first is the reference the others are divided by, measured in
the same run since this machine's speed varies between runs): the median wall time of
``--repeats`` forwards of ``ControlledWan.velocity`` on one ``--frames`` clip (no gradient, as
sampling runs it) and of ``--repeats`` training steps (forward, the weighted flow-matching loss,
backward, AdamW) at ``--batch`` clips, on a random-initialised model of the preset (its speed
does not depend on the weights). From these: one chunk of sampling (``--sample-steps`` forwards),
one demo of ``--demo-frames`` frames (``ceil((F - 1) / (frames - 1))`` chunks, as
``ChunkedSampler`` overlaps one frame), ``--num`` demos, and ``--train-steps`` training steps.
Codec, prompt and frame I/O are left out: the DiT dominates.

    .venv/bin/python benchmarks/completion_cost.py [--preset small-cpu] [--sizes 64x48,128x128]
        [--frames 17] [--sample-steps 20] [--demo-frames 120] [--num 200] [--train-steps 2707]
        [--batch 2] [--repeats 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

from r2rdreamer.commands.options import parse_size
from r2rdreamer.core.errors import InputError


def _median_time(fn, repeats: int) -> float:
    fn()  # warm-up: allocator, kernels
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def measure(preset: str, width: int, height: int, frames: int, batch: int, repeats: int) -> tuple[float, float]:
    """``(forward s, training step s)`` of ``preset`` on ``frames x height x width`` clips."""
    import torch

    from r2rdreamer.completion.wan.checkpoint import build
    from r2rdreamer.completion.wan.loss import weighted_flow_matching

    cm = build(preset, seed=0)
    model, spatial = cm.model, cm.codec.spatial
    g = torch.Generator().manual_seed(0)
    shape = (model.latent_channels, frames, height // spatial, width // spatial)

    def inputs(b: int):
        x = torch.randn(b, *shape, generator=g)
        return x, torch.randn(b, *shape, generator=g), torch.rand(b, 1, *shape[1:], generator=g)

    x, c, q = inputs(1)
    text = cm.prompt(["move the object"])
    tau = torch.full((1,), 0.5)
    with torch.no_grad():
        forward = _median_time(lambda: model.velocity(x, c, q, tau, text), repeats)

    xb, cb, qb = inputs(batch)
    x0, tb = torch.randn_like(xb), torch.full((batch,), 0.5)
    params = [p for p in cm.modules().parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=1e-4)

    def step():
        opt.zero_grad(set_to_none=True)
        v = model.velocity(0.5 * x0 + 0.5 * xb, cb, qb, tb, cm.prompt(["move the object"] * batch))
        weighted_flow_matching(v, x0, xb, qb, 2.0).backward()
        opt.step()

    return forward, _median_time(step, repeats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="small-cpu", choices=["small-cpu"], help="a pixel-codec preset")
    ap.add_argument("--sizes", default="64x48,128x128", help="WxH clip sizes; the first is the reference")
    ap.add_argument("--frames", type=int, default=17, help="frames per clip (a sampling chunk)")
    ap.add_argument("--sample-steps", type=int, default=20, help="forwards per chunk (SamplerConfig.steps)")
    ap.add_argument("--demo-frames", type=int, default=120, help="frames of one augmented demo")
    ap.add_argument("--num", type=int, default=200, help="augmented demos")
    ap.add_argument("--train-steps", type=int, default=2707)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    import torch

    from r2rdreamer.completion.wan.model import PRESETS

    torch.set_num_threads(args.threads)
    sizes = [parse_size(s, "--sizes") for s in args.sizes.split(",")]
    grid = 2 * PRESETS[args.preset].pixel_spatial  # the DiT's 2x2 patches of 4x4 codec cells
    for w, h in sizes:
        if w % grid or h % grid:
            raise InputError(f"{w}x{h} is not a multiple of {grid} px, the {args.preset} DiT's patch", "--sizes")
    chunks = math.ceil((args.demo_frames - 1) / (args.frames - 1))
    print(f"{args.preset}, {args.frames}-frame clips, {args.threads} thread(s), median of {args.repeats}; "
          f"a demo of {args.demo_frames} frames = {chunks} chunks of {args.sample_steps} forwards")
    print("| size | forward | x ref | train step (batch {b}) | x ref | {n} demos | {s} train steps |"
          .format(b=args.batch, n=args.num, s=args.train_steps))
    print("|---|---|---|---|---|---|---|")
    ref = None
    for w, h in sizes:
        fwd, stp = measure(args.preset, w, h, args.frames, args.batch, args.repeats)
        ref = ref or (fwd, stp)
        demos_h = fwd * args.sample_steps * chunks * args.num / 3600
        print(f"| {w}x{h} | {fwd:.3f} s | {fwd / ref[0]:.1f} | {stp:.3f} s | {stp / ref[1]:.1f} | "
              f"{demos_h:.1f} h | {stp * args.train_steps / 3600:.1f} h |", flush=True)


if __name__ == "__main__":
    try:
        main()
    except InputError as e:  # a bad size or preset: one line, nothing measured
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
