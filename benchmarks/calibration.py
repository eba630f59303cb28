"""How well ``r2rdreamer calibrate`` recovers a miscalibrated camera from the arm.

Per task, one demo is recorded with the front camera's stated pose off by ``--error``
(``sim record --calibration-error M,DEG``, 160x120, seed 40 + task index, as
``tests/perception/test_calibrate.py``), plus the same with RealSense-like depth noise
(``--noise``). ``refine_extrinsics`` runs on ``--frames`` frames (with ``--focal``, the focal
length too; give the error a third value, e.g. ``0.02,2,1``). Printed per recording: the
median arm depth residual before and after, the pose error left against the true pose the
simulator rendered from, and the focal error left (%).

    .venv/bin/python benchmarks/calibration.py [--error 0.02,2] [--frames 12] [--size 160x120] [--focal]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

EXE = str(Path(sys.executable).with_name("r2rdreamer"))
TASKS = ("pot_food", "hang_cup", "build_bridge", "cover_object")


def main() -> None:
    from r2rdreamer.io import open_dataset
    from r2rdreamer.perception.calibrate import pose_difference, refine_extrinsics
    from r2rdreamer.robot.model import robot_model

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--error", default="0.02,2")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--focal", action="store_true", help="refine the focal length too")
    args = ap.parse_args()
    print("| task | depth | residual before -> after (mm) | error left (mm / deg) | focal error left (%) |\n"
          "|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for i, task in enumerate(TASKS):
            for noise in ([], ["--noise"]):
                src = Path(tmp) / f"{task}{'_noisy' if noise else ''}"
                subprocess.run([EXE, "sim", "record", "--task", task, "--episodes", "1", "--seed", str(40 + i),
                                "--out", str(src), "--size", args.size, "--calibration-error", args.error, "--quiet",
                                *noise], check=True, capture_output=True)
                ep = open_dataset(src).episode(0)
                true = np.asarray(ep.provenance.extra["sim"]["true_T_world_cam"]["front"])
                c = refine_extrinsics([ep], robot_model(ep.robot.description), "front", args.frames, focal=args.focal)
                dt, dr = pose_difference(c.T_world_cam_after, true)
                h = ep.cameras["front"].image_size[1]
                f_true = 0.5 * h / np.tan(np.deg2rad(ep.provenance.extra["sim"]["true_fovy_deg"]["front"]) / 2)
                print(f"| {task} | {'noisy' if noise else 'clean'} | {1000 * c.residual_before_m:.2f} -> "
                      f"{1000 * c.residual_after_m:.2f} | {1000 * dt:.2f} / {dr:.3f} | "
                      f"{100 * (c.K_after[0, 0] / f_true - 1):+.3f} |", flush=True)


if __name__ == "__main__":
    main()
