"""Resumable policy training: the whole training state, written every ``save_every`` steps.

A long CPU training (hours per Table 1 cell) must survive a killed process or a machine that
goes away. ``policy train`` keeps ``state.pt`` in the run's staging folder
(``.RUN.partial/``): the weights, the optimiser's moments, the learning-rate schedule, the
weight average, the losses so far, the global RNG state, and where the loader was in its
epoch (its generator's state at the epoch's start and the batches already taken). Running the
same command again continues from it, and the finished policy is the one an uninterrupted run
makes (``tests/policy/test_resume.py`` checks the weights are equal). A staging folder whose
state belongs to another training (other settings or dataset) is refused, not overwritten.
"""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from r2rdreamer.core.errors import InputError
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.ema import WeightAverage

STATE_FILE = "state.pt"
LATER_SETTINGS = {"patience": 0, "keep_best": False}  # their defaults


def training_key(dataset: Path, config: PolicyTrainConfig, validation: Path | None = None) -> str:
    """What a checkpoint must match to be resumed: the dataset's path, the held-out dataset's
    when there is one, and every setting but the wall-clock budget (``minutes`` counts the
    current process only)."""
    # settings added after checkpoints were first written count only when set, so those resume
    settings = {k: v for k, v in asdict(config).items()
                if k != "minutes" and not (k in LATER_SETTINGS and v == LATER_SETTINGS[k])}
    key = {"dataset": str(Path(dataset).resolve()), "config": settings}
    if validation is not None:  # absent otherwise, so checkpoints written before it was kept still resume
        key["validation"] = str(Path(validation).resolve())
    return json.dumps(key, sort_keys=True, default=list)


@dataclass
class Progress:
    """Where a training stands: ``step`` optimiser steps done, ``batches`` of them in the current
    epoch, whose order the loader's generator drew from ``epoch_rng``; ``losses`` per step;
    ``seconds`` of training loop (all processes so far) that made this state."""

    step: int
    batches: int
    epoch_rng: torch.Tensor
    losses: list[float]
    torch_rng: torch.Tensor
    cuda_rng: list[torch.Tensor] | None = None
    seconds: float = 0.0  # absent from checkpoints written before it was kept: 0
    validation: list = field(default_factory=list)  # [step, held-out loss] pairs (policy train --val)
    best: dict | None = None  # validate.BestHeldOut.state(), with --val


def save(folder: Path, key: str, progress: Progress, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
         schedule, ema: WeightAverage | None) -> Path:
    """Write ``folder/state.pt`` atomically (a process killed while writing leaves the last one)."""
    state = {"key": key, "progress": asdict(progress), "model": model.state_dict(), "optimizer": optimizer.state_dict(),
             "schedule": schedule.state_dict() if schedule is not None else None,
             "ema": {"step": ema.step, "shadow": ema.shadow} if ema is not None else None}
    path = Path(folder) / STATE_FILE
    part = path.with_name(STATE_FILE + ".tmp")
    torch.save(state, part)
    os.replace(part, path)
    return path


def load(folder: Path, key: str) -> dict | None:
    """The state saved in ``folder`` (None when there is none); a state of another training
    (``key`` differs) or an unreadable one is an ``InputError`` naming the folder."""
    path = Path(folder) / STATE_FILE
    if not path.is_file():
        return None
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError) as err:  # truncated or foreign
        raise InputError(f"holds an unreadable training state ({type(err).__name__}); remove the folder to start "
                         "over", str(folder)) from None
    if state.get("key") != key:
        raise InputError("holds the checkpoint of another training (other settings or dataset); train with the "
                         "same settings to resume it, or remove the folder to start over", str(folder))
    return state


def restore(state: dict, model: torch.nn.Module, optimizer: torch.optim.Optimizer, schedule,
            ema: WeightAverage | None) -> Progress:
    """Load ``state`` into the training's objects; returns its progress."""
    model.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    if schedule is not None:
        schedule.load_state_dict(state["schedule"])
    if ema is not None:
        ema.step = state["ema"]["step"]
        for mine, saved in zip(ema.shadow, state["ema"]["shadow"]):
            mine.copy_(saved)
    return Progress(**state["progress"])


def rng_now(device: str | torch.device) -> dict:
    """The global RNG states a training step draws from (noise, timesteps, crops)."""
    cuda = torch.cuda.get_rng_state_all() if torch.device(device).type == "cuda" else None
    return {"torch_rng": torch.get_rng_state(), "cuda_rng": cuda}


def set_rng(progress: Progress) -> None:
    """Put the global RNG states back to where ``progress`` was saved."""
    torch.set_rng_state(progress.torch_rng)
    if progress.cuda_rng is not None:
        torch.cuda.set_rng_state_all(progress.cuda_rng)
