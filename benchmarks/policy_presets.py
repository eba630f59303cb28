"""What a Diffusion Policy setting buys on the ladder's first rung, and what it costs.

For each task and each variant (a named ``PolicyTrainConfig`` mapping: preset, overrides,
EMA, LR schedule, steps), train on the task's one source demo (the Table 1 ``1`` cell's data:
``sim record --seed SEED --episodes 1`` at ``--size``, front camera) and roll the policy out
10 times from that demo's own configuration (``policy eval --at-source``): L1 holds at >= 8/10.
Each finished (task, variant) appends one JSON line to ``--results`` (committed, skipped when
present): successes, the stages reached, steps, final loss, training seconds per step, rollout
seconds, the exact commands. Run it at low priority beside other work; the seconds are only
comparable between variants run the same way.

    .venv/bin/python benchmarks/policy_presets.py --out presets --tasks pot_food \\
        --variants base,ema_cosine [--results docs/results/presets.jsonl] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import shlex
import time
from pathlib import Path

import yaml

from _run import run  # benchmarks/ is on the path when run as a script
from _window import with_window

# name -> PolicyTrainConfig mapping, plus ``size``: the demo's image size (default --size), and
# ``window``: image_crop is the window holding the task's workspace up to this height (m; _window.py)
DDPM = {"noise_scheduler_type": "DDPM", "num_inference_steps": 100}
VARIANTS: dict[str, dict] = {
    "base": {"preset": "cpu", "steps": 3000},
    "ema_cosine": {"preset": "cpu", "steps": 3000, "ema": 0.9999, "lr_schedule": "cosine"},
    "fast64": {"size": "64x64", "preset": "cpu", "steps": 6000, "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4,
               "overrides": DDPM},
    # fast64 with more steps: fast64's loss fell until the cosine schedule took the LR to ~0
    "long64": {"size": "64x64", "preset": "cpu", "steps": 10000, "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4,
               "overrides": DDPM},
    # long64 at twice the resolution: objects four times the pixels, ResNet-18's last map 4x4 instead of 2x2
    "long128": {"size": "128x128", "preset": "cpu", "steps": 10000, "ema": 0.9999, "lr_schedule": "cosine",
                "lr": 3e-4, "overrides": DDPM},
    # long64 on a 17000-step schedule: as many epochs of hang_cup's demo as long64 gave pot_food's
    "long64_17k": {"size": "64x64", "preset": "cpu", "steps": 17000, "ema": 0.9999, "lr_schedule": "cosine",
                   "lr": 3e-4, "overrides": DDPM},
    # long64 with ResNet-18 cut after stage 2 (policy train's encoder_stages): a 7x7 map instead of 2x2,
    # the two deepest stages not computed; batch 32, 1.5x batch 8's samples per second with this
    # encoder, so 11000 steps are 79 epochs of a 30-demo set (4463 frames), 6084 s for build_bridge's cell here
    "cut64": {"size": "64x64", "preset": "cpu", "steps": 11000, "batch": 32, "ema": 0.9999, "lr_schedule": "cosine",
              "lr": 3e-4, "encoder_stages": 2, "overrides": DDPM},
    # cut64 on 128x128 renders cut to the window that holds the task's workspace up to 0.15 m (table1.py's
    # task_config: image_crop, 48x91 px for build_bridge, about the pixels of 64x64): twice the linear
    # resolution on the objects for about cut64's compute; the first pick's x tolerance (+-15 mm) is 0.6 px at
    # 64x64 and 1.2 px here (benchmarks/action_tolerance.py)
    "window128": {"size": "128x128", "window": 0.15, "preset": "cpu", "steps": 11000, "batch": 32, "ema": 0.9999,
                  "lr_schedule": "cosine", "lr": 3e-4, "encoder_stages": 2, "overrides": DDPM},
    # cut64's policy on 128x128 recordings, resized to 64x64 by its encoder (policy train's image_resize):
    # the augmentation lifts 128x128 depth and re-renders the arm at 128x128, which at 64x64 comes out
    # 5 dB closer to the simulator's own frames than augmenting a 64x64 source (benchmarks/augment_resolution.py)
    "cut64_128": {"size": "128x128", "image_resize": [64, 64], "preset": "cpu", "steps": 11000, "batch": 32,
                  "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4, "encoder_stages": 2, "overrides": DDPM},
    # cut64_128 with the auxiliary object-position loss (policy train's object_loss, weight 1): its encoder is
    # taught where the objects start, as the localisation probe is, beside the denoising loss
    "obj64_128": {"size": "128x128", "image_resize": [64, 64], "preset": "cpu", "steps": 11000, "batch": 32,
                  "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4, "encoder_stages": 2, "object_loss": 1.0,
                  "overrides": DDPM},
    # obj64_128 with its image encoder pretrained per task (table1.py only, benchmarks/_pretrain.py): the
    # localisation probe's encoder, taught every object's (x, y) on 2000 workspace scenes, which every cell
    # of the task starts from (a from-scratch encoder on 30 scenes misses held-out objects by 6-8 cm)
    "pre64_128": {"size": "128x128", "image_resize": [64, 64], "preset": "cpu", "steps": 11000, "batch": 32,
                  "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4, "encoder_stages": 2, "object_loss": 1.0,
                  "overrides": DDPM,
                  "encoder_pretrain": {"train": 2000, "steps": 4000, "batch": 32, "seed": 0, "threads": 2}},
    # pre64_128 with the pretrained encoder kept fixed (policy train's encoder_frozen): trained on 30 demos,
    # pre64_128's encoder lost most of what it was taught (a fixed readout 0.6 cm before, 4.0 cm after);
    # no object loss, which with a fixed encoder would train only its own head, dropped after training
    "frz64_128": {"size": "128x128", "image_resize": [64, 64], "preset": "cpu", "steps": 11000, "batch": 32,
                  "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4, "encoder_stages": 2, "encoder_frozen": True,
                  "overrides": DDPM,
                  "encoder_pretrain": {"train": 2000, "steps": 4000, "batch": 32, "seed": 0, "threads": 2}},
    # one observation frame: half the image encoder's work per sample, so more steps per hour
    "lean64": {"size": "64x64", "preset": "cpu", "steps": 10000, "ema": 0.9999, "lr_schedule": "cosine", "lr": 3e-4,
               "overrides": {**DDPM, "n_obs_steps": 1}},
}

# frz64_128 with an encoder pretrained on scenes that show the arm over the objects (the probe's --arm approach):
# the arm-at-home encoder, kept fixed, lost the objects by about 10 cm once the arm came over them (D3)
VARIANTS["frza64_128"] = {**VARIANTS["frz64_128"],
                          "encoder_pretrain": {**VARIANTS["frz64_128"]["encoder_pretrain"], "arm": "approach"}}

# the ceiling of locating the objects (policy train's object_state, images off): obj64_128's schedule on the state and
# every object's exact start pose instead of the camera; privileged, a diagnostic of the demos and the policy, not a
# Table 1 setting (128x128 only names the recordings it reuses)
VARIANTS["oracle_128"] = {"size": "128x128", "preset": "cpu", "steps": 11000, "batch": 32, "ema": 0.9999,
                          "lr_schedule": "cosine", "lr": 3e-4, "overrides": DDPM, "images": False, "object_state": True}
# oracle_128 with the UNet twice as wide (the cpu preset's 64-128-256 is a quarter of Diffusion Policy's published widths)
VARIANTS["oracle_w128_128"] = {**VARIANTS["oracle_128"], "overrides": {**DDPM, "down_dims": [128, 256, 512]}}
# the two with noise on the normalised proprioceptive state in training (policy train's state_noise), so the
# policy reads the objects' poses at every step instead of carrying on along the arm's own motion
VARIANTS["oracle_n10_128"] = {**VARIANTS["oracle_128"], "state_noise": 0.1}
VARIANTS["oracle_w128_n10_128"] = {**VARIANTS["oracle_w128_128"], "state_noise": 0.1}
# frza64_128 (the fixed encoder pretrained with the arm in view) with oracle_w128_128's wider UNet: the image
# setting to try once the wide UNet carries L2 from exact object poses
VARIANTS["frza_w128_128"] = {**VARIANTS["frza64_128"],
                             "overrides": {**VARIANTS["frza64_128"].get("overrides", {}), "down_dims": [128, 256, 512]}}
# obj64_128 (images at 64x64 with the object loss, the only image setting with held-out successes) with
# oracle_w128_128's wider UNet: the image counterpart of the wide object-state ceiling
VARIANTS["obj_w128_128"] = {**VARIANTS["obj64_128"],
                            "overrides": {**VARIANTS["obj64_128"]["overrides"], "down_dims": [128, 256, 512]}}
# oracle_w128_128's finished run of the same cell trained on for its schedule again (a warm restart: table1.py's
# `continue`), twice the epochs at the cost of one more run: does a longer budget tighten the grasps?
VARIANTS["oracle_w128_x2_128"] = {**VARIANTS["oracle_w128_128"], "continue": "oracle_w128_128"}
# oracle_w128_128 stopped by its held-out demos (table1.py --heldout N; policy train's patience and keep_best): the
# weights of the checkpoint with the lowest held-out denoising loss, once 4 checkpoints (2000 steps) in a row have not
# lowered it; the schedule stays the 11000 steps' (S14b)
VARIANTS["oracle_w128_best_128"] = {**VARIANTS["oracle_w128_128"], "patience": 4, "keep_best": True}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="datasets and runs (not committed)")
    ap.add_argument("--tasks", default="pot_food")
    ap.add_argument("--variants", default="base,ema_cosine")
    ap.add_argument("--results", type=Path, default=Path("docs/results/presets.jsonl"))
    ap.add_argument("--size", default="96x96")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    done = set()
    if args.results.is_file():
        done = {(r["task"], r["variant"]) for r in map(json.loads, args.results.read_text().splitlines()) if r}
    for task in args.tasks.split(","):
        for name in args.variants.split(","):
            if name not in VARIANTS:
                raise SystemExit(f"unknown variant {name!r} ({', '.join(VARIANTS)})")
            if (task, name) in done:
                continue
            settings = dict(VARIANTS[name])
            if "encoder_pretrain" in settings or "continue" in settings:
                raise SystemExit(f"variant {name!r} pretrains its encoder per task or continues another setting's "
                                 "run of a cell: run it with table1.py")
            size = settings.pop("size", args.size)
            settings = with_window(settings, task, size)  # a window: the task's image_crop at this size
            source = args.out / "data" / f"{task}_source_{size}"
            log: list[str] = []
            if not source.exists():
                run(log, "sim", "record", "--task", task, "--episodes", "1", "--seed", str(args.seed), "--out",
                    str(source), "--size", size, "--cameras", "front", "--quiet")
            else:
                log.append(" ".join(["r2rdreamer", "sim", "record", "--task", task, "--episodes", "1", "--seed",
                                     str(args.seed), "--out", str(source), "--size", size, "--cameras", "front",
                                     "--quiet"]))
            config = args.out / f"{name}.yaml"
            config.parent.mkdir(parents=True, exist_ok=True)
            config.write_text(yaml.safe_dump({**settings, "seed": args.seed}))
            runs = args.out / "runs" / f"{task}_{name}"
            t0 = time.perf_counter()
            train = ("policy", "train", str(source), "--out", str(runs), "--config", str(config))
            if runs.exists():  # trained before: the command is still recorded
                log.append(" ".join(["r2rdreamer", *map(shlex.quote, train)]))
            else:
                run(log, *train)
            t1 = time.perf_counter()
            run(log, "policy", "eval", str(runs), "--task", task, "--at-source", "--videos", "2")
            t2 = time.perf_counter()
            meta = json.loads((runs / "run.json").read_text())
            report = json.loads((runs / "eval_source" / "eval.json").read_text())
            row = {"task": task, "variant": name, "size": size, "config": settings, "train_config": meta["config"], "successes": report["successes"],
                   "trials": report["trials"], "stages": report["stages"], "steps": meta["steps"],
                   "epochs": meta["epochs"], "final_loss": meta["final_loss"],
                   "train_s_per_step": round(meta["seconds"] / meta["steps"], 3), "train_s": round(t1 - t0, 1),
                   "eval_s": round(t2 - t1, 1), "commands": log, "finished": time.strftime("%Y-%m-%d %H:%M")}
            args.results.parent.mkdir(parents=True, exist_ok=True)
            with args.results.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(f"{task} {name}: L1 {row['successes']}/{row['trials']}, loss {row['final_loss']:.4f}, "
                  f"{row['train_s_per_step']:.2f} s/step, eval {row['eval_s']:.0f} s; stages {row['stages']}", flush=True)
    if args.results.is_file():
        print("\nL1 (the one-demo policy from its own configuration; target >= 8/10):")
        for r in map(json.loads, args.results.read_text().splitlines()):
            print(f"  {r['task']:13s} {r['variant']:15s} {r['successes']}/{r['trials']}  loss {r['final_loss']:.4f}  "
                  f"{r['train_s_per_step']:.2f} s/step  {r['steps']} steps")


if __name__ == "__main__":
    main()
