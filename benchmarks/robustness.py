"""The pipeline on sources recorded the way a real rig records them, without ground truth.

Per task and condition, one source demo is recorded (``sim record --seed SEED --episodes 1``,
front camera, ``--size``, default 320x240) under the condition's options, then processed as a
user would:

1. ``depth --fill-holes`` when the depth has drop-outs (conditions with noise);
2. ``calibrate --focal`` (``+calibrate`` conditions: the pose and the focal length; its output
   goes to every later step);
3. ``segment --prompts`` with the ``flow`` tracker from one box per object on frame 0 (what a
   user draws), scored against the simulator's masks (``--truth``): the tracker's mask IoU;
4. ``augment`` the tracked dataset into ``--num`` demos (classical completion) at ``--out-size``
   (default 160x120, the policies' scale);
5. ``sim replay --render``: replay success, and ground truth filmed by the true camera with the
   source's arm colour and light; ``score``: PSNR / SSIM of the completed frames, and inside
   the holes, against it.

Conditions: ``clean``; each alone (``noise``, ``calibration`` 2 cm / 2 deg / 1 % focal,
``human``, ``appearance``); ``all`` (``--realistic``); ``all+calibrate``. Each finished
(task, condition) appends one JSON line to ``--results`` (committed; skipped when present):
the figures, the calibration error left (``+calibrate``), seconds and the exact commands.

    .venv/bin/python benchmarks/robustness.py --out robust [--tasks pot_food,...] [--conditions clean,all]
        [--num 20] [--size 320x240] [--out-size 160x120] [--results docs/results/robustness.jsonl]
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np
import yaml

from _run import run  # benchmarks/ is on the path when run as a script

TASKS = ("pot_food", "hang_cup", "build_bridge", "cover_object")
CALIBRATION_ERROR = "0.02,2,1"
CONDITIONS: dict[str, list[str]] = {
    "clean": [],
    "noise": ["--noise", "1"],
    "calibration": ["--calibration-error", CALIBRATION_ERROR],
    "human": ["--human", "1"],
    "appearance": ["--appearance"],
    "all": ["--realistic"],
    "all+calibrate": ["--realistic"],
}


def box_prompts(src: Path, out: Path) -> None:
    """One box per object around its frame-0 mask: what a user draws on the first frame."""
    from r2rdreamer.io import open_dataset

    ep = open_dataset(src).episode(0)
    cam = next(iter(ep.cameras.values()))
    mask = np.asarray(cam.mask(0))
    objects = []
    for label, name in sorted(ep.object_names.items()):
        ys, xs = np.nonzero(mask == label)
        if len(xs):
            objects.append({"name": name, "box": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1]})
    out.write_text(yaml.safe_dump({"camera": cam.name, "objects": objects}, sort_keys=False))


def calibration_left(src: Path, calib: Path) -> dict:
    """Pose (mm, degrees) and focal (%) error of the stated and the refined calibration against
    the true camera."""
    from r2rdreamer.io import open_dataset
    from r2rdreamer.perception.calibrate import pose_difference

    ep = open_dataset(src).episode(0)
    true = np.asarray(ep.provenance.extra["sim"]["true_T_world_cam"]["front"])
    stated = ep.cameras["front"].T_world_cam[0]
    fixed = yaml.safe_load(calib.read_text())["cameras"]["front"]
    before, after = pose_difference(stated, true), pose_difference(np.asarray(fixed["T_world_cam"]), true)
    h = ep.cameras["front"].image_size[1]
    f_true = 0.5 * h / np.tan(np.deg2rad(ep.provenance.extra["sim"]["true_fovy_deg"]["front"]) / 2)
    return {"before_mm": round(1000 * before[0], 2), "before_deg": round(before[1], 3),
            "before_focal_pct": round(100 * (ep.cameras["front"].K[0, 0] / f_true - 1), 3),
            "after_mm": round(1000 * after[0], 2), "after_deg": round(after[1], 3),
            "after_focal_pct": round(100 * (fixed["K"][0][0] / f_true - 1), 3)}


def one(task: str, condition: str, root: Path, args) -> dict:
    log: list[str] = []
    t0 = time.perf_counter()
    src = root / "source"
    run(log, "sim", "record", "--task", task, "--episodes", "1", "--seed", str(args.seed), "--out", str(src), "--size",
        args.size, "--cameras", "front", "--quiet", *CONDITIONS[condition])
    if condition != "clean" and any(c in CONDITIONS[condition] for c in ("--noise", "--realistic")):
        run(log, "depth", str(src), "--out", str(root / "filled"), "--fill-holes")
        src = root / "filled"
    calib: list[str] = []
    left = None
    if condition.endswith("+calibrate"):
        run(log, "calibrate", str(src), "--out", str(root / "calibration.yaml"), "--focal")
        calib = ["--calibration", str(root / "calibration.yaml")]
        left = calibration_left(root / "source", root / "calibration.yaml")
    box_prompts(src, root / "prompts.yaml")
    run(log, "segment", str(src), "--prompts", str(root / "prompts.yaml"), "--out", str(root / "tracked"), "--truth",
        "--report", str(root / "iou.json"), "--quiet", *calib)
    iou = json.loads((root / "iou.json").read_text())
    run(log, "augment", str(root / "tracked"), "--out", str(root / "run"), "--num", str(args.num), "--seed",
        str(args.seed), "--size", args.out_size, "--save-control", "--previews", "0", "--workers", "1", "--quiet",
        *calib)
    run(log, "sim", "replay", str(root / "run" / "dataset"), "--render", str(root / "truth"), "--out",
        str(root / "replay.json"), "--quiet")
    judged = json.loads((root / "replay.json").read_text())
    run(log, "score", str(root / "run"), "--truth", str(root / "truth"), "--out", str(root / "score.json"))
    score = json.loads((root / "score.json").read_text())["overall"]
    return {"task": task, "condition": condition, "size": args.size, "out_size": args.out_size,
            "augmented": judged["episodes"], "successes": judged["successes"],
            "success_rate": round(judged["success_rate"], 3), "mask_iou": round(iou["mean"], 3),
            "completed_psnr": round(score["completed_frame_psnr"], 2),
            "completed_ssim": round(score["completed_frame_ssim"], 3),
            "control_known_psnr": round(score["control_known_psnr"], 2),
            "holes_psnr": round(score["completed_holes_psnr"], 2), "holes_ssim": round(score["completed_holes_ssim"], 3),
            "hole_fraction": round(score["hole_fraction"], 4), "calibration_left": left,
            "seconds": round(time.perf_counter() - t0, 1), "commands": log, "finished": time.strftime("%Y-%m-%d %H:%M")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="work folder (not committed)")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--num", type=int, default=20)
    ap.add_argument("--size", default="320x240", help="the source's frames (what the tracker sees)")
    ap.add_argument("--out-size", default="160x120", help="the augmented demos' frames (what is scored)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--results", type=Path, default=Path("docs/results/robustness.jsonl"))
    args = ap.parse_args()
    rows = [json.loads(x) for x in args.results.read_text().splitlines() if x] if args.results.is_file() else []
    done = {(r["task"], r["condition"]) for r in rows}
    for task in args.tasks.split(","):
        for condition in args.conditions.split(","):
            if condition not in CONDITIONS:
                raise SystemExit(f"unknown condition {condition!r} ({', '.join(CONDITIONS)})")
            if (task, condition) in done:
                continue
            root = args.out / task / condition.replace("+", "_")
            if root.exists():
                shutil.rmtree(root)
            root.mkdir(parents=True)
            try:
                row = one(task, condition, root, args)
            except RuntimeError as err:  # a broken stage is a result too: say which
                row = {"task": task, "condition": condition, "failed": str(err)[:1500],
                       "finished": time.strftime("%Y-%m-%d %H:%M")}
            args.results.parent.mkdir(parents=True, exist_ok=True)
            with args.results.open("a") as f:
                f.write(json.dumps(row) + "\n")
            rows.append(row)
            print(_line(row), flush=True)
    print(table(rows, args.tasks.split(",")))


def _line(r: dict) -> str:
    if "failed" in r:
        return f"{r['task']} {r['condition']}: FAILED {r['failed'].splitlines()[0]}"
    return (f"{r['task']} {r['condition']}: success {r['successes']}/{r['augmented']}, IoU {r['mask_iou']:.3f}, "
            f"completed {r['completed_psnr']:.2f} dB, holes {r['holes_psnr']:.2f} dB ({r['seconds']:.0f} s)")


def table(rows: list[dict], tasks: list[str]) -> str:
    """The README's table: per task and condition, and the completed PSNR against clean."""
    out = ["| task | condition | replay success | tracker IoU | completed PSNR / SSIM (vs clean) | holes PSNR / SSIM "
           "| calibration left (mm / deg) |", "|---|---|---|---|---|---|---|"]
    for task in tasks:
        mine = {r["condition"]: r for r in rows if r["task"] == task}
        clean = mine.get("clean")
        for condition in CONDITIONS:
            r = mine.get(condition)
            if r is None:
                continue
            if "failed" in r:
                out.append(f"| {task} | {condition} | failed: {r['failed'].splitlines()[0][:80]} | | | | |")
                continue
            delta = f" ({r['completed_psnr'] - clean['completed_psnr']:+.2f})" if clean and "failed" not in clean else ""
            left = r.get("calibration_left")
            cal = f"{left['after_mm']:.1f} / {left['after_deg']:.2f}" if left else ""
            out.append(f"| {task} | {condition} | {r['successes']}/{r['augmented']} = {r['success_rate']:.2f} | "
                       f"{r['mask_iou']:.3f} | {r['completed_psnr']:.2f} dB / {r['completed_ssim']:.3f}{delta} | "
                       f"{r['holes_psnr']:.2f} dB / {r['holes_ssim']:.3f} | {cal} |")
    return "\n".join(out)


if __name__ == "__main__":
    main()
