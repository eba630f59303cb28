"""At which resolution should a source be augmented for a policy that sees small images?

A policy trained at 64x64 can be given augmented demos made two ways: augment a 64x64 source
(the depth the objects are lifted from then has a few pixels per object, and the arm is
re-rendered at 64x64), or augment a larger source and let the policy resize its images (lerobot's
``resize_shape``). Per ``--sizes`` entry this records one source demo of ``--task`` at that size
(front camera), augments it into ``--num`` demos with every object placed over the task's
workspace (``table1.py``'s placement config, classical completion), renders the simulator's
ground truth of the same episodes (``sim replay --render``), and compares the two at the
policy's ``--policy-size`` after the same antialiased bilinear resize the policy applies
(``torchvision``'s ``Resize``): PSNR over the whole frame, and over the task objects' pixels
(the truth's masks, resized the same way, over half covered). Printed per size: both PSNRs
(over every frame of every demo), the episodes the simulator replays successfully, and the
seconds ``augment`` took.

The headline, fixed before any result: the whole-frame PSNR at the policy's size, per source size.

    .venv/bin/python benchmarks/augment_resolution.py [--task build_bridge] [--sizes 64x64,256x256]
        [--policy-size 64x64] [--num 10] [--seed 0] [--workers 1] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _window import encoder_resize  # noqa: E402  (benchmarks/ is not a package)
from table1 import workspace_run_config  # noqa: E402

EXE = str(Path(sys.executable).with_name("r2rdreamer"))


def cli(*args: str) -> str:
    return subprocess.run([EXE, *args], capture_output=True, text=True, check=True).stdout


def compare(augmented: Path, truth: Path, size: tuple[int, int]) -> dict[str, float]:
    """Squared errors of ``augmented``'s front frames against ``truth``'s at ``size``: PSNR (dB)
    over whole frames and over the truth's object pixels, pooled over every frame."""
    from r2rdreamer.io import open_dataset

    aug, ref = open_dataset(augmented), open_dataset(truth)
    sse = {"frame": 0.0, "objects": 0.0}
    count = {"frame": 0, "objects": 0}
    for i in range(len(aug)):
        a, t = aug.episode(i).cameras["front"], ref.episode(i).cameras["front"]
        for rgb, truth_rgb, mask in zip(a.rgb, t.rgb, t.masks):  # a frame at a time: memory stays flat
            out, gt = encoder_resize(rgb[None], size)[0], encoder_resize(truth_rgb[None], size)[0]
            objects = encoder_resize((mask > 0).reshape(1, *mask.shape[:2], 1), size)[0, ..., 0] > 0.5
            d2 = ((out - gt) ** 2).sum(-1)
            sse["frame"] += float(d2.sum())
            count["frame"] += d2.size * 3
            sse["objects"] += float(d2[objects].sum())
            count["objects"] += int(objects.sum()) * 3
    return {k: float(10 * np.log10(255.0 ** 2 / max(sse[k] / max(count[k], 1), 1e-12))) for k in sse}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="build_bridge")
    ap.add_argument("--sizes", default="64x64,256x256")
    ap.add_argument("--policy-size", default="64x64")
    ap.add_argument("--num", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args()
    policy_size = tuple(int(v) for v in args.policy_size.lower().split("x"))
    rows = {"task": args.task, "num": args.num, "seed": args.seed, "policy_size": args.policy_size, "sizes": {}}
    print(f"{args.task}: {args.num} augmented demos per source size, compared at {args.policy_size}")
    print("| source size | PSNR, whole frame | PSNR, object pixels | replayed successfully | augment s |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for text in args.sizes.split(","):
            root = Path(tmp) / text
            root.mkdir()
            source, aug, truth = root / "source", root / "aug", root / "truth"
            cli("sim", "record", "--task", args.task, "--episodes", "1", "--seed", str(args.seed), "--out",
                str(source), "--size", text, "--cameras", "front", "--quiet")
            config = workspace_run_config(source, args.task, root / "workspace.yaml")
            t0 = time.perf_counter()
            cli("augment", str(source), "--out", str(aug), "--num", str(args.num), "--seed", str(args.seed),
                "--config", str(config), "--completion", "classical", "--previews", "0", "--workers",
                str(args.workers), "--quiet")
            seconds = time.perf_counter() - t0
            cli("sim", "replay", str(aug / "dataset"), "--render", str(truth), "--out", str(root / "replay.json"),
                "--quiet")
            judged = json.loads((root / "replay.json").read_text())
            psnr = compare(aug / "dataset", truth, policy_size)
            rows["sizes"][text] = {"psnr_frame_db": psnr["frame"], "psnr_objects_db": psnr["objects"],
                                   "replayed": judged["successes"], "episodes": judged["episodes"],
                                   "augment_s": round(seconds, 1)}
            print(f"| {text} | {psnr['frame']:.2f} dB | {psnr['objects']:.2f} dB | "
                  f"{judged['successes']}/{judged['episodes']} | {seconds:.0f} |", flush=True)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
