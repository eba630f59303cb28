"""Streaming read/write throughput and peak memory per format, for two episode lengths.

Each measurement runs in a fresh process so peak RSS belongs to that step alone. Prints, per
format: write and read frames/s (640x480 RGB + depth + mask) and peak RSS of write and read,
for a short and a long episode, then the long/short peak-memory ratios (target: ~1, i.e.
memory independent of episode length). The source episode cycles through 8 pre-rendered
sample frames, so the write figure measures the writer, not the sample renderer.

    .venv/bin/python benchmarks/io_stream.py [--short 100] [--long 1000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEP = r"""
import json, resource, sys, time
from dataclasses import replace
from pathlib import Path
import numpy as np
from r2rdreamer.core.episode import CameraStream
from r2rdreamer.core.frames import LoaderFrames
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.io.synthetic import sample_episode
mode, fmt, path, n = sys.argv[1], sys.argv[2], Path(sys.argv[3]), int(sys.argv[4])
if mode == "write":
    ep = sample_episode(n, (640, 480))
    c = ep.cameras["front"]
    ring = [(c.rgb[t], c.depth[t], c.mask(t)) for t in np.linspace(0, n - 1, 8).astype(int)]
    frames = lambda i: LoaderFrames(n, lambda t: ring[t % 8][i], ring[0][i].shape, ring[0][i].dtype)
    ep = replace(ep, cameras={"front": CameraStream("front", frames(0), c.K, c.T_world_cam, frames(1), frames(2))})
t0 = time.perf_counter()
if mode == "write":
    write_dataset(iter([ep]), path, fmt)
else:
    cam = open_dataset(path).episode(0).cameras["front"]
    for t in range(cam.num_frames):
        cam.rgb[t]; cam.depth[t]; cam.mask(t)
dt = time.perf_counter() - t0
print(json.dumps({"seconds": dt, "fps": n / dt, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def step(mode: str, fmt: str, path: Path, n: int) -> dict:
    out = subprocess.run([sys.executable, "-c", STEP, mode, fmt, str(path), str(n)], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--short", type=int, default=100)
    ap.add_argument("--long", type=int, default=1000)
    ap.add_argument("--formats", default="lerobot,hdf5,folder")
    args = ap.parse_args()
    print(f"{'format':<8} {'frames':>6} {'write fps':>10} {'write peak MB':>14} {'read fps':>9} {'read peak MB':>13}")
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in args.formats.split(","):
            peaks = []
            for n in (args.short, args.long):
                path = Path(tmp) / f"{fmt}_{n}{'.hdf5' if fmt == 'hdf5' else ''}"
                w = step("write", fmt, path, n)
                r = step("read", fmt, path, n)
                peaks.append((w["peak_rss_mb"], r["peak_rss_mb"]))
                print(f"{fmt:<8} {n:>6} {w['fps']:>10.1f} {w['peak_rss_mb']:>14.0f} {r['fps']:>9.1f} "
                      f"{r['peak_rss_mb']:>13.0f}", flush=True)
            print(f"{fmt:<8} peak memory ratio {args.long}/{args.short} frames: write "
                  f"{peaks[1][0] / peaks[0][0]:.2f}, read {peaks[1][1] / peaks[0][1]:.2f}", flush=True)


if __name__ == "__main__":
    start = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - start:.0f} s")
