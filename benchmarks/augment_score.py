"""`augment` end to end, judged and scored by the simulator (the figures the README quotes).

Per task: `sim record` one source demo, `augment` it into N demos with the classical and the
`none` completion backends (same seed: the same plans), `sim replay` the augmented demos
(success rate) with `--render` (ground truth of the same episodes), and `score` both
backends against that truth.

    .venv/bin/python benchmarks/augment_score.py [--num 20] [--size 160x120] [--workers 2] [--tasks pot_food,...]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from r2rdreamer.sim.tasks import TASKS

EXE = str(Path(sys.executable).with_name("r2rdreamer"))


def cli(*args: str) -> str:
    return subprocess.run([EXE, *args], capture_output=True, text=True, check=True).stdout


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num", type=int, default=20)
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print("| task | augmented | sim success | backend | control PSNR / SSIM (known px) | completed PSNR / SSIM (holes) "
          "| hole px | augment s |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks.split(","):
            root = Path(tmp) / task
            src = root / "source"
            cli("sim", "record", "--task", task, "--episodes", "1", "--seed", str(args.seed), "--out", str(src),
                "--size", args.size, "--cameras", "front", "--quiet")
            runs = {}
            for backend in ("classical", "none"):
                t0 = time.perf_counter()
                cli("augment", str(src), "--out", str(root / backend), "--num", str(args.num), "--seed", str(args.seed),
                    "--completion", backend, "--save-control", "--previews", "0", "--workers", str(args.workers),
                    "--quiet")
                runs[backend] = time.perf_counter() - t0
            truth, replay = root / "truth", root / "replay.json"
            cli("sim", "replay", str(root / "classical" / "dataset"), "--render", str(truth), "--out", str(replay),
                "--quiet")
            judged = json.loads(replay.read_text())
            for backend in ("classical", "none"):
                out = root / f"score_{backend}.json"
                cli("score", str(root / backend / "dataset"), "--truth", str(truth), "--out", str(out))
                o = json.loads(out.read_text())["overall"]
                print(f"| {task} | {judged['episodes']} | {judged['successes']}/{judged['episodes']} = "
                      f"{judged['success_rate']:.2f} | {backend} | {o['control_known_psnr']:.2f} dB / "
                      f"{o['control_known_ssim']:.3f} | {o['completed_holes_psnr']:.2f} dB / "
                      f"{o['completed_holes_ssim']:.3f} | {100 * o['hole_fraction']:.1f}% | {runs[backend]:.0f} |",
                      flush=True)


if __name__ == "__main__":
    main()
