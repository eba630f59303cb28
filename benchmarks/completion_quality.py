"""Does the learned completion beat the classical one inside holes? (the README's table)

1. Records one source demo per task for training pairs (seed 100) and one for evaluation
   (seed 200), 160x120 front camera.
2. Writes self-supervised pairs (projection-consistent and object-drop, 17 frames at 64x48)
   from the training demos, and held-out pairs from the evaluation demos.
3. Trains the `small-cpu` preset for `--minutes` (or `--train-steps`) on the training pairs.
4. On the held-out pairs (ground truth = the clip itself): PSNR / SSIM inside the holes and a
   flicker figure (mean |frame t+1 - frame t warped by the ground truth's DIS flow| inside the
   holes, 8-bit levels) for black holes (none), classical, the learned model's raw output and
   learned + composition.
5. On augmented demos of the evaluation sources (64x48, `--augmented` per task): the `score`
   command against the simulator's renders for none, classical, wan without the fused
   background (the model fills every unknown pixel) and wan (the default: unknown environment
   pixels the fused background knows are control pixels).

    .venv/bin/python benchmarks/completion_quality.py [--minutes 30 | --train-steps N] [--pairs 240]
        [--heldout 24] [--augmented 4] [--steps 20] [--out DIR] [--checkpoint CKPT] [--tasks pot_food,...]

``--checkpoint`` evaluates a trained checkpoint (skips writing training pairs and training).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.completion.base import CompletionContext, compose
from r2rdreamer.completion.classical import ClassicalCompletion
from r2rdreamer.completion.metrics import masked_mse, psnr_from_sse, ssim_map
from r2rdreamer.completion.wan.checkpoint import load
from r2rdreamer.completion.wan.pairs import PairConfig, load_pair, write_pairs
from r2rdreamer.completion.wan.sample import ChunkedSampler, SamplerConfig
from r2rdreamer.completion.wan.train import TrainConfig, train
from r2rdreamer.io import open_dataset
from r2rdreamer.projection.render import ENVIRONMENT, ControlFrame
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.tasks import TASKS

EXE = str(Path(sys.executable).with_name("r2rdreamer"))


def cli(*args: str) -> None:
    subprocess.run([EXE, *args], capture_output=True, text=True, check=True)


def record(root: Path, seed: int) -> list[Path]:
    paths = []
    for task in TASKS:
        path = root / f"{task}_{seed}"
        if not path.exists():  # a kept --out folder reuses its sources
            cli("sim", "record", "--task", task, "--episodes", "1", "--seed", str(seed), "--out", str(path),
                "--size", "160x120", "--cameras", "front", "--quiet")
        paths.append(path)
    return paths


def scenes(paths: list[Path]) -> list[SourceScene]:
    out = []
    for p in paths:
        ep = open_dataset(p).episode(0)
        out.append(SourceScene(ep, robot_model(ep.robot.description)))
    return out


def classical(target: np.ndarray, holes: np.ndarray) -> list[np.ndarray]:
    frames = [ControlFrame(f * ~q[..., None], f, q, np.ones(q.shape, np.float32), np.full(q.shape, ENVIRONMENT))
              for f, q in zip(target, holes)]
    return list(ClassicalCompletion().complete(frames, CompletionContext()))


class Score:
    """PSNR / SSIM inside holes and flow-warped flicker, accumulated over clips."""

    def __init__(self) -> None:
        self.sse, self.n, self.ssim, self.flicker = 0.0, 0, [], []

    def add(self, out: list[np.ndarray], target: np.ndarray, holes: np.ndarray) -> None:
        dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
        for t, (o, g, q) in enumerate(zip(out, target, holes)):
            if q.any():
                sse, n = masked_mse(o, g, q)
                self.sse, self.n = self.sse + sse, self.n + n
                self.ssim.append(float(ssim_map(o, g)[q].mean()))
            if t and q.any():
                prev, cur = cv2.cvtColor(target[t - 1], cv2.COLOR_RGB2GRAY), cv2.cvtColor(g, cv2.COLOR_RGB2GRAY)
                flow = dis.calc(cur, prev, None)  # where each pixel of t was at t - 1
                h, w = q.shape
                grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1).astype(np.float32) + flow
                warped = cv2.remap(out[t - 1], grid[..., 0], grid[..., 1], cv2.INTER_LINEAR)
                self.flicker.append(float(np.abs(warped.astype(np.float64) - o)[q].mean()))

    def row(self) -> str:
        return (f"{psnr_from_sse(self.sse, self.n):.2f} dB / {np.mean(self.ssim):.3f} | "
                f"{np.mean(self.flicker):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=30.0, help="training's wall-clock budget")
    ap.add_argument("--train-steps", type=int, default=None, help="a training step budget instead of --minutes "
                    "(the same model on a loaded or another machine)")
    ap.add_argument("--pairs", type=int, default=240)
    ap.add_argument("--heldout", type=int, default=24)
    ap.add_argument("--augmented", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20, help="sampling steps")
    ap.add_argument("--out", type=Path, default=None, help="keep the work folder here (default: temporary)")
    ap.add_argument("--checkpoint", type=Path, default=None, help="evaluate this checkpoint instead of training")
    ap.add_argument("--tasks", default=",".join(TASKS), help="the tasks whose augmented demos are scored "
                    "(held-out pairs always come from every task)")
    args = ap.parse_args()
    if unknown := set(args.tasks.split(",")) - set(TASKS):
        ap.error(f"--tasks: unknown task {sorted(unknown)[0]!r}")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        train_src = record(root / "src", 100) if args.checkpoint is None else []
        eval_src = record(root / "src", 200)
        config = PairConfig(frames=17, size=(64, 48))  # 160x120 scaled: square pixels, as the sim renders
        if args.checkpoint is None:
            write_pairs(scenes(train_src), root / "pairs", args.pairs, seed=1, config=config, previews=2)
        if not (root / "heldout" / "index.json").is_file():
            write_pairs(scenes(eval_src), root / "heldout", args.heldout, seed=2, config=config, previews=0)
        print(f"sources and pairs: {time.perf_counter() - t0:.0f} s", flush=True)
        ckpt = args.checkpoint or root / "train" / "checkpoint"
        if args.checkpoint is None:
            t0 = time.perf_counter()
            cm = train(TrainConfig(pairs=str(root / "pairs"), out=str(root / "train"), preset="small-cpu",
                                   steps=args.train_steps or 10**6,
                                   minutes=None if args.train_steps else args.minutes, save_every=50),
                       log=lambda m: print(m, flush=True))
            print(f"trained small-cpu for {time.perf_counter() - t0:.0f} s ({cm.step} steps of batch 2)", flush=True)
        cm = load(ckpt)
        print(f"checkpoint: {cm.preset.name}, {cm.step} steps", flush=True)
        cm.modules().eval()
        scores = {k: Score() for k in ("none", "classical", "learned", "learned + composition")}
        index = json.loads((root / "heldout" / "index.json").read_text())
        for i, entry in enumerate(index["pairs"]):
            pair = load_pair(root / "heldout", entry)
            target, holes = pair["target"], pair["holes"]
            control = target * ~holes[..., None]
            sampler = ChunkedSampler(cm.model, cm.codec, cm.prompt([pair["prompt"]]), 17, SamplerConfig(args.steps,
                                                                                                      seed=i))
            raw = list(sampler(zip(control, holes)))
            scores["none"].add(list(control), target, holes)
            scores["classical"].add(classical(target, holes), target, holes)
            scores["learned"].add(raw, target, holes)
            scores["learned + composition"].add([compose(c, q, r) for c, q, r in zip(control, holes, raw)], target,
                                                holes)
        print(f"\nheld-out pairs ({len(index['pairs'])} clips of 17 frames at 64x48, "
              f"{100 * np.mean([e['hole_share'] for e in index['pairs']]):.1f}% holes):\n")
        print("| backend | holes PSNR / SSIM | flicker (levels) |\n|---|---|---|")
        for name, s in scores.items():
            print(f"| {name} | {s.row()} |", flush=True)
        configs = {"wan": root / "wan.yaml", "wan, no background": root / "wan_model_only.yaml"}
        for name, cfg in configs.items():
            cfg.write_text(f"completion:\n  wan:\n    steps: {args.steps}\n    background: {name == 'wan'}\n")
        backends = ("none", "classical", "wan, no background", "wan")
        print("\naugmented demos, scored against the simulator's renders (64x48):\n")
        print("| task | backend | completed in holes PSNR / SSIM | unknown px |\n|---|---|---|---|")
        for src in eval_src:
            task = src.name.rsplit("_", 1)[0]
            if task not in args.tasks.split(","):
                continue
            for backend in backends:
                out = root / "aug" / task / backend.replace(", ", "_").replace(" ", "_")
                extra = ["--completion-checkpoint", str(ckpt), "--config", str(configs[backend])] \
                    if backend in configs else []
                cli("augment", str(src), "--out", str(out), "--num", str(args.augmented), "--size", "64x48",
                    "--completion", backend.split(",")[0], "--save-control", "--previews", "0", "--workers", "2",
                    "--quiet", *extra)
            truth = root / "aug" / task / "truth"
            cli("sim", "replay", str(root / "aug" / task / "none" / "dataset"), "--render", str(truth), "--out",
                str(root / "aug" / task / "replay.json"), "--quiet")
            for backend in backends:
                folder = backend.replace(", ", "_").replace(" ", "_")
                report = root / "aug" / task / f"score_{folder}.json"
                cli("score", str(root / "aug" / task / folder / "dataset"), "--truth", str(truth), "--out", str(report))
                o = json.loads(report.read_text())["overall"]
                print(f"| {task} | {backend} | {o['completed_holes_psnr']:.2f} dB / {o['completed_holes_ssim']:.3f} | "
                      f"{100 * o['hole_fraction']:.1f}% |", flush=True)


if __name__ == "__main__":
    main()
