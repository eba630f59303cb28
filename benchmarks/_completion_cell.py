"""The learned completion a task's ``1+aug-wan`` cell augments with, made when not given.

``--wan-checkpoint`` names one; without it, ``table1.py`` trains the weight-free ``small-cpu``
preset on self-supervised pairs (``completion pairs``: projection-consistent and object-drop
clips) of the task's own source demo, the one video a user with one demo has, at the policy's
image resolution: the policy config's ``image_resize`` (height, width) where it has one, else
the recording's ``--size``. Augmentation then runs the model at that resolution
(``completion.wan.size``) and composes at the recording's, so the control pixels keep the
recording's values and only the holes come from the model. The pairs, the training run and its
config live under ``OUT/data/<size>/<task>_completion<W>x<H>/``; pairs that exist are reused,
and training resumes from its last checkpoint (``completion train`` does).
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from r2rdreamer.commands.options import parse_size
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.files import write_text_whole

FRAMES, BATCH, SAVE_EVERY = 17, 2, 50  # completion_quality.py's measured setting (with --wan-pairs 240)


def model_size(policy_config: Path | None, size: str, window: float | None = None) -> tuple[int, int] | None:
    """``(width, height)`` the policy sees its whole images at: ``image_resize`` of its config
    (``[height, width]``), else the recording's ``WxH``. ``None`` where the policy crops them
    (``image_crop``, or a setting's ``window``): it then sees its window at more pixels than that."""
    settings = {} if policy_config is None else yaml.safe_load(policy_config.read_text()) or {}
    if window is not None or settings.get("image_crop"):
        return None
    if settings.get("image_resize"):
        h, w = settings["image_resize"]
        return int(w), int(h)
    return parse_size(size)


def completion_checkpoint(source: Path, data: Path, name: str, args, log: list[str], cli, made) -> tuple[Path, dict]:
    """The checkpoint folder a ``1+aug-wan`` cell of the task recorded in ``source`` augments with,
    and what its summary keeps of it: ``--wan-checkpoint`` as given (run at the policy's size, or,
    where the policy crops, ``size`` None, at the checkpoint's ``trained_size``), or one trained
    here (``--wan-steps`` steps of batch 2 on ``--wan-pairs`` clips, seeded by ``--seed``), which
    a cropping policy refuses. ``cli`` and ``made`` are table1's command runners, so every
    command lands in the cell's ``log``."""
    size = model_size(args.policy_config, args.size, args.window)
    if args.wan_checkpoint is not None:
        given = Path(args.wan_checkpoint)
        return given, {"checkpoint": str(given), "size": None if size is None else list(size), "trained_here": False}
    if size is None:
        raise InputError("the 1+aug-wan cell trains its completion for the policy's whole image, and this setting "
                         "crops it (image_crop or window); give --wan-checkpoint")
    w, h = size
    root = data / f"{name}_completion{w}x{h}"
    pairs = root / f"pairs{args.wan_pairs}"
    made(log, pairs, "completion", "pairs", str(source), "--out", str(pairs), "--num", str(args.wan_pairs),
         "--frames", str(FRAMES), "--size", f"{w}x{h}", "--seed", str(args.seed), "--previews", "0")
    run = root / f"run{args.wan_pairs}_{args.wan_steps}steps"  # a run of other steps never stands in for this one
    config = write_text_whole(run.with_suffix(".yaml"), yaml.safe_dump(
        {"preset": "small-cpu", "steps": args.wan_steps, "batch": BATCH, "save_every": SAVE_EVERY, "seed": args.seed}))
    cli(log, "completion", "train", "--config", str(config), "--pairs", str(pairs), "--out", str(run), echo=True)
    return run / "checkpoint", {"checkpoint": str(run / "checkpoint"), "size": [w, h], "trained_here": True,
                                "pairs": args.wan_pairs, "frames": FRAMES, **training_figures(run)}


def training_figures(run: Path) -> dict:
    """Steps, the mean loss of the last ``SAVE_EVERY`` steps and the loss of the first ones, from
    a ``completion train`` run's ``log.jsonl``."""
    losses = [json.loads(line)["loss"] for line in (run / "log.jsonl").read_text().splitlines() if line]
    tail, head = losses[-SAVE_EVERY:], losses[:SAVE_EVERY]
    return {"steps": len(losses), "final_loss": round(sum(tail) / len(tail), 5),
            "first_loss": round(sum(head) / len(head), 5)}


def wan_run_config(workspace: Path, size: list[int] | None, path: Path) -> Path:
    """The workspace run config (``workspace_run_config``'s) with the model's resolution added
    (none: the model runs at its checkpoint's ``trained_size``, or the recording's where it
    records none)."""
    settings = yaml.safe_load(workspace.read_text()) or {}
    if size is not None:
        settings.setdefault("completion", {}).setdefault("wan", {})["size"] = list(size)
    return write_text_whole(path, yaml.safe_dump(settings))
