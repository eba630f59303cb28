"""Does a trained policy fit its demos and miss new ones, or miss both? Open loop, on its own
training demos and on held-out demos of the same task (``r2rdreamer.policy.validate``).

For each dataset: the denoising loss on ``--frames`` frames spread over it (the same seeded
noise for every dataset) and the end-effector position error of sampled action chunks against
the demos' (median and range, cm), then the held-out / training ratios. Held-out demos come
from ``sim record`` with a seed the training demos did not use, e.g. for a cell trained on
``--placement workspace --seed 0`` demos:

    .venv/bin/python -m r2rdreamer.cli sim record --task build_bridge --episodes 16 --seed 1 \
        --placement workspace --out HELDOUT --size 128x128 --cameras front --quiet
    .venv/bin/python benchmarks/heldout_gap.py RUN --heldout HELDOUT [--frames 256] [--seed 0] [--log FILE.jsonl]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from r2rdreamer.core.errors import InputError


def describe(name: str, fit) -> str:
    err = fit.position_error_m
    where = "" if err is None else (f", chunk position error a median {100 * err[1]:.1f} cm "
                                    f"({100 * err[0]:.1f}-{100 * err[2]:.1f})")
    return f"{name}: {fit.frames} frames of {fit.episodes} demos, loss {fit.loss:.4f}{where}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--heldout", type=Path, required=True, help="a LeRobot dataset of demos the run did not train on")
    ap.add_argument("--frames", type=int, default=256, help="frames read per dataset, spread over its episodes")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log", type=Path, default=None, help="a JSON-lines file the row is appended to")
    args = ap.parse_args()
    try:
        row = gap(args)
    except InputError as err:
        ap.error(str(err))  # one line, exit 2
    print(json.dumps(row))
    if args.log is not None:
        with args.log.open("a") as f:
            f.write(json.dumps(row) + "\n")


def gap(args) -> dict:
    """The row: both datasets' fits and the held-out / training ratios (printed as it goes)."""
    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.validate import fit

    policy, pre, post, meta = load_run(args.run)
    if meta["policy"] != "diffusion":
        raise InputError(f"a {meta['policy']} run; this script reads Diffusion Policy runs", str(args.run))
    training = Path(meta["dataset"])
    if training.resolve() == args.heldout.resolve():
        raise InputError("is the run's own training dataset", f"--heldout {args.heldout}")
    own = fit(policy, pre, post, meta, training, args.frames, args.batch, args.seed)
    held = fit(policy, pre, post, meta, args.heldout, args.frames, args.batch, args.seed)
    print(describe("training demos", own))
    print(describe("held-out demos", held))
    row = {"run": str(args.run), "steps": meta["steps"], "epochs": meta["epochs"], "seed": args.seed,
           "training": own.to_dict(), "heldout": held.to_dict(), "loss_ratio": round(held.loss / own.loss, 2)}
    line = f"held-out / training: loss x{row['loss_ratio']:.2f}"
    if own.position_error_m is not None:
        row["position_error_ratio"] = round(held.position_error_m[1] / own.position_error_m[1], 2)
        line += f", median chunk position error x{row['position_error_ratio']:.2f}"
    print(line)
    return row


if __name__ == "__main__":
    main()
