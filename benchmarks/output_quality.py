"""What ``output.crf`` buys: size against PSNR of the LeRobot RGB videos we write.

One pot_food demo is recorded in the simulator at ``--size`` (front camera, frames kept
uncompressed in memory), then written with ``write_lerobot`` at each CRF (lerobot's AV1
encoder; depth is written too but not counted) and decoded back. Printed per CRF: the RGB
video's size (kB, and per frame), and the PSNR of the decoded frames against the simulator's
frames (mean over frames, with the worst frame).

    .venv/bin/python benchmarks/output_quality.py [--crfs 20,25,30,35,40] [--size 256x256] [--seed 0]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 10 * np.log10(255.0 ** 2 / max(mse, 1e-12))


def main() -> None:
    from r2rdreamer.io import open_dataset
    from r2rdreamer.io.lerobot_writer import write_lerobot
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import record_demo
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--crfs", default="20,25,30,35,40")
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    task = make_task("pot_food")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (w, h))
    rec = record_demo(env, task.sample_poses(np.random.default_rng(args.seed)), "e", seed=args.seed)
    try:
        ep = rec.episode
        cam = next(iter(ep.cameras))
        truth = [np.asarray(ep.cameras[cam].rgb[t]) for t in range(ep.num_frames)]
        print(f"pot_food, {ep.num_frames} frames at {w}x{h}; lerobot default CRF 30\n")
        print("| CRF | RGB video (kB) | per frame (kB) | PSNR mean (dB) | PSNR worst frame (dB) |\n|---|---|---|---|---|")
        with tempfile.TemporaryDirectory() as tmp:
            for crf in (int(v) for v in args.crfs.split(",")):
                out = Path(tmp) / f"crf{crf}"
                write_lerobot(iter([ep]), out, rgb_crf=crf)
                size = sum(p.stat().st_size for p in (out / "videos").rglob("*.mp4") if "observation.images" in str(p))
                decoded = open_dataset(out).episode(0).cameras[cam].rgb
                scores = [psnr(decoded[t], truth[t]) for t in range(ep.num_frames)]
                print(f"| {crf} | {size / 1024:.0f} | {size / 1024 / ep.num_frames:.2f} | {np.mean(scores):.2f} | "
                      f"{np.min(scores):.2f} |", flush=True)
    finally:
        rec.store.close()
        env.close()


if __name__ == "__main__":
    main()
