"""Does the weight-free ``flow`` tracker keep the objects? (the README's segmentation table)

Records one demo per task with the simulator (640x480 front camera by default), then tracks the
objects with the ``flow`` backend from first-frame prompts, two ways: the ground-truth masks of
frame 0 (``mask``) and their bounding boxes (``box``, GrabCut inside). Prints the mean IoU
against the simulator's masks over every frame, per object and per task.

    .venv/bin/python benchmarks/segment_iou.py [--seed 300] [--size 640x480] [--out DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import r2rdreamer.sim  # noqa: F401  (MuJoCo's GL set-up before anything imports mujoco)
from r2rdreamer.io import open_dataset
from r2rdreamer.perception import make_segmenter
from r2rdreamer.perception.base import ObjectPrompt
from r2rdreamer.perception.quality import IoUReport
from r2rdreamer.perception.video import VideoInput
from r2rdreamer.robot.model import robot_model
from r2rdreamer.sim.tasks import TASKS

EXE = str(Path(sys.executable).with_name("r2rdreamer"))


def prompts(mask0: np.ndarray, names: dict[int, str], kind: str) -> list[ObjectPrompt]:
    out = []
    for i, name in names.items():
        m = mask0 == i
        if kind == "mask":
            out.append(ObjectPrompt(i, name, 0, mask=m))
        else:
            ys, xs = np.nonzero(m)
            out.append(ObjectPrompt(i, name, 0, box=(xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=300)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        procs = [subprocess.Popen([EXE, "sim", "record", "--task", task, "--episodes", "1", "--seed", str(args.seed),
                                   "--out", str(root / task), "--size", args.size, "--cameras", "front", "--format",
                                   "folder", "--quiet"], stdout=subprocess.DEVNULL) for task in TASKS
                 if not (root / task).exists()]
        for p in procs:
            if p.wait():
                raise SystemExit("recording failed")
        rows = []
        for task in TASKS:
            ep = open_dataset(root / task).episode(0)
            video = VideoInput.from_episode(ep, robot=robot_model(ep.robot.description))
            mask0 = np.asarray(video.truth[0])
            for kind in ("mask", "box"):
                seg = make_segmenter("flow")
                session = seg.start(video)
                for p in prompts(mask0, ep.object_names, kind):
                    seg.add_prompt(session, p)
                report = IoUReport(dict(ep.object_names))
                t0 = time.perf_counter()
                for frame in seg.propagate(session):
                    report.add(frame.labels, np.asarray(video.truth[frame.t]))
                dt = time.perf_counter() - t0
                objects = ", ".join(f"{ep.object_names[i]} {report.mean(i):.3f}" for i in ep.object_names)
                rows.append(f"| {task} | {kind} | {report.mean():.3f} | {objects} | {ep.num_frames} frames, "
                            f"{dt / ep.num_frames * 1000:.0f} ms/frame |")
                print(rows[-1], flush=True)
        print(f"\nflow tracker, mean IoU over whole episodes ({args.size}, seed {args.seed}):\n")
        print("| task | prompt | task mean | per object | time |\n|---|---|---|---|---|")
        print("\n".join(rows))


if __name__ == "__main__":
    main()
