"""A task's pretrained image encoder for a policy setting with an ``encoder_pretrain`` block.

Diffusion Policy's published runs start their ResNet from pretrained weights; none can be
downloaded here, and a from-scratch encoder taught by 30 demos places held-out objects 6-8 cm off
(``docs/results.md``). A setting with ``encoder_pretrain`` gives every cell of a task the same
encoder instead, trained by ``localisation_probe.py`` to regress every object's world (x, y) on
``train`` workspace scenes rendered with the arm at home (its own seeds, apart from the
evaluation set and from every demo's draw), then started from by ``policy train``'s
``encoder_weights``. The block's keys: ``train`` (scenes), ``steps``, ``batch``, ``seed``,
``threads`` (the probe's), and optionally ``arm`` (the probe's ``--arm``: ``approach`` shows the
arm over the objects in most scenes). The encoder and the probe's figures live under ``OUT/encoders/``; a
file that exists is reused, and the probe's command is recorded either way.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

from r2rdreamer.core.errors import InputError

PROBE = Path(__file__).with_name("localisation_probe.py")
KEYS = ("train", "steps", "batch", "seed", "threads")
OPTIONAL = {"arm": "home"}  # optional keys of the block and their defaults (the probe's --arm)


def _given(block: dict) -> list[str]:
    """The block's keys that name the encoder: every required one, then the optional ones set to
    other than their defaults (so a block without them keeps its earlier file name and command)."""
    return [*KEYS, *(k for k, default in OPTIONAL.items() if block.get(k, default) != default)]


def encoder_file(out: Path, task: str, size: str, block: dict) -> Path:
    """Where the encoder of ``task`` at ``size`` for ``block`` lives under ``out`` (its settings, and
    the task's revision when above 1, in the name)."""
    from r2rdreamer.sim.tasks import revision_tag

    tag = "_".join(f"{k}{block[k]}" for k in _given(block))
    return out / "encoders" / f"{revision_tag(task)}_{size}_{tag}.safetensors"


def probe_command(task: str, size: str, block: dict, settings: dict, path: Path) -> list[str]:
    """The probe's command line that trains and saves the encoder ``path`` for a policy of ``settings``."""
    missing = [k for k in KEYS if k not in block]
    if missing or set(block) - set(KEYS) - set(OPTIONAL):
        raise InputError(f"encoder_pretrain needs exactly {', '.join(KEYS)} (and may have {', '.join(OPTIONAL)}); "
                         f"got {sorted(block)}")
    cmd = [sys.executable, str(PROBE), "--task", task, "--sizes", size, "--order-look-alikes",
           *[a for k in _given(block) for a in (f"--{k}", str(block[k]))],
           "--out", str(path.with_suffix(".json")), "--save-encoder", str(path)]
    if settings.get("encoder_stages") is not None:
        cmd += ["--encoder-stages", str(settings["encoder_stages"])]
    if settings.get("image_resize") is not None:
        h, w = settings["image_resize"]
        cmd += ["--resize", f"{w}x{h}"]
    if settings.get("image_crop") is not None:
        raise InputError("encoder_pretrain does not take a setting with image_crop (the probe sees whole frames)")
    return cmd


def with_pretrained_encoder(settings: dict, task: str, size: str, out: Path, log: list[str]) -> dict:
    """``settings`` (a ``PolicyTrainConfig`` mapping) with its ``encoder_pretrain`` block replaced
    by ``encoder_weights``, the task's encoder, trained unless it exists; without a block, as it is."""
    block = settings.get("encoder_pretrain")
    if block is None:
        return settings
    settings = {k: v for k, v in settings.items() if k != "encoder_pretrain"}
    path = encoder_file(out, task, size, block)
    cmd = probe_command(task, size, block, settings, path)
    log.append(shlex.join([".venv/bin/python", "benchmarks/localisation_probe.py", *cmd[2:]]))
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        print(f"{task}: pretraining the image encoder ({block['train']} workspace scenes, {block['steps']} steps)",
              flush=True)
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode or not path.is_file():
            raise SystemExit(f"{shlex.join(cmd)} failed:\n{done.stderr[-2000:]}")
        print("\n".join("    " + line for line in done.stdout.splitlines()), flush=True)
    return {**settings, "encoder_weights": str(path)}


def pretrain_figures(encoder_weights: str | None) -> dict | None:
    """The probe's figures for an encoder file made here (its sibling ``.json``), else None."""
    if not encoder_weights:
        return None
    figures = Path(encoder_weights).with_suffix(".json")
    return json.loads(figures.read_text()) if figures.is_file() else None
