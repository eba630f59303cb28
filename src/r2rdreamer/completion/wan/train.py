"""Training the controlled model on self-supervised pairs (``r2rdreamer completion train``).

Each step draws a batch of pairs (from ``(seed, step)``), encodes the clean clip ``x_1`` and
its black-filled control ``c`` with the codec, samples ``tau ~ U(0, 1)`` and noise, and takes
an AdamW step on the weighted flow-matching loss. Half the batches (``reference_share``) are
conditioned on the clip's first frame as the reference (what every chunk after the first
sees at inference); the prompt is dropped with probability ``text_dropout``. The run folder
holds ``checkpoint/`` (inference weights), ``train_state.pt`` (optimizer, step: resume),
``log.jsonl`` and ``loss.png``. Mixed precision (bf16) and gradient checkpointing apply on
CUDA.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from r2rdreamer.completion.wan.checkpoint import build, load, save
from r2rdreamer.completion.wan.model import CompletionModel
from r2rdreamer.completion.wan.latents import latent_mask, video_tensor
from r2rdreamer.completion.wan.lora import add_lora, lora_parameters
from r2rdreamer.completion.wan.loss import noised, weighted_flow_matching
from r2rdreamer.completion.wan.pairs import load_pair, read_index
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.mapping import to_mapping
from r2rdreamer.utils.device import pick_device
from r2rdreamer.utils.plots import loss_plot


@dataclass(frozen=True)
class TrainConfig:
    """Attributes:
        pairs: the pair folder (``completion pairs``); out: the run folder.
        preset: a random-init preset (``small-cpu``, ``tiny``) or null with ``init``.
        init: a checkpoint to start from; overrides: DiT config entries replacing the preset's.
        steps: optimisation steps; minutes: a wall-clock budget (stops early), or null.
        batch, lr, weight_decay: AdamW settings; lam: the loss weight lambda.
        text_dropout, reference_share: condition dropout and the share of reference batches.
        trainable: ``full``; ``control`` (patch embedding and a learned prompt encoder only:
            the control branch of a pretrained DiT); or ``lora`` (the control branch plus LoRA
            adapters of rank ``lora_rank`` on every attention projection).
        grad_checkpointing, device: memory and placement; save_every: checkpoint period.
    """

    pairs: str = ""
    out: str = ""
    preset: str | None = "small-cpu"
    init: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    steps: int = 1000
    minutes: float | None = None
    batch: int = 2
    lr: float = 3e-4
    weight_decay: float = 0.01
    lam: float = 2.0
    text_dropout: float = 0.1
    reference_share: float = 0.5
    trainable: str = "full"
    lora_rank: int = 16
    lora_alpha: float | None = None
    grad_checkpointing: bool = False
    device: str = "auto"
    save_every: int = 100
    seed: int = 0

    def __post_init__(self) -> None:
        if self.trainable not in ("full", "control", "lora"):
            raise ValueError(f"trainable must be 'full', 'control' or 'lora', got {self.trainable!r}")
        if self.steps < 1 or self.batch < 1 or self.save_every < 1:
            raise ValueError("steps, batch and save_every must be >= 1")


def _parameters(cm: CompletionModel, config: TrainConfig) -> list[torch.nn.Parameter]:
    """Select (and, for ``lora``, add) what trains; trainable weights are kept in float32."""
    transformer = cm.model.transformer
    if config.trainable == "lora" and cm.lora is None:
        cm.lora = add_lora(transformer, config.lora_rank, config.lora_alpha)
    prompt = list(cm.prompt.parameters()) if getattr(cm.prompt, "trainable", True) else []
    if config.trainable == "full":
        params = list(cm.model.parameters()) + prompt
    else:
        params = list(transformer.patch_embedding.parameters()) + prompt
        if config.trainable == "lora":
            params += lora_parameters(transformer)
    cm.trainable = config.trainable
    for p in cm.modules().parameters():
        p.requires_grad_(False)
    for p in params:
        p.data = p.data.float()
        p.requires_grad_(True)
    return params


def train(config: TrainConfig, log=print) -> CompletionModel:
    """Run (or resume) training; returns the trained model (also saved under ``out``)."""
    pairs_root, out = Path(config.pairs), Path(config.out)
    entries = read_index(pairs_root)
    device = pick_device(config.device)
    state_path, ckpt = out / "train_state.pt", out / "checkpoint"
    resume = state_path.is_file() and ckpt.is_dir()
    if resume:
        cm = load(ckpt, device)
    elif config.init:
        cm = load(Path(config.init), device)
    elif config.preset:
        cm = build(config.preset, config.seed, config.overrides)
    else:
        raise InputError("give a preset or an init checkpoint", "preset")
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs have been read: a refusal writes nothing
    (out / "train_config.json").write_text(json.dumps(to_mapping(config), indent=1))
    cm.to(device)
    if config.grad_checkpointing and device == "cuda":
        cm.model.transformer.enable_gradient_checkpointing()
    params = _parameters(cm, config)
    opt = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
    losses: list[float] = []
    if resume:
        state = torch.load(state_path, map_location=device, weights_only=False)
        opt.load_state_dict(state["optimizer"])
        losses = list(state["losses"])
    codec, model = cm.codec, cm.model
    cm.modules().train()
    t_start, step = time.perf_counter(), cm.step
    autocast = torch.autocast("cuda", dtype=torch.bfloat16) if device == "cuda" else torch.autocast("cpu", enabled=False)
    while step < config.steps:
        rng = np.random.default_rng([config.seed, step])
        batch = [load_pair(pairs_root, entries[int(i)]) for i in rng.integers(len(entries), size=config.batch)]
        target = np.stack([b["target"] for b in batch])
        cm.trained_size = (target.shape[-2], target.shape[-3])
        holes = np.stack([b["holes"] for b in batch])
        control = target * ~holes[..., None]
        prompts = ["" if rng.random() < config.text_dropout else b["prompt"] for b in batch]
        g = torch.Generator().manual_seed(int(rng.integers(2**31)))
        with torch.no_grad():
            x1 = codec.encode(video_tensor(target).to(device))
            c = codec.encode(video_tensor(control).to(device))
        q = latent_mask(torch.from_numpy(holes).to(device), codec.temporal, codec.spatial)
        tau = torch.rand(config.batch, generator=g).to(device)
        x0, x_tau = noised(x1, tau, g)
        reference, valid = None, None
        if rng.random() < config.reference_share:
            reference = x1[:, :, :1]
            valid = torch.ones(1, 1, x1.shape[2], 1, 1, device=device)
            valid[:, :, 0] = 0
        with autocast:
            v = model.velocity(x_tau, c, q, tau, cm.prompt(prompts), reference)
        loss = weighted_flow_matching(v.float(), x0, x1, q, config.lam, valid)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        step += 1
        losses.append(float(loss.detach()))
        out_of_time = config.minutes is not None and time.perf_counter() - t_start > 60 * config.minutes
        if step % config.save_every == 0 or step == config.steps or out_of_time:
            cm.step = step
            _save(cm, opt, losses, out)
            log(f"step {step}: loss {np.mean(losses[-config.save_every:]):.4f} "
                f"({time.perf_counter() - t_start:.0f} s)")
        if out_of_time:
            break
    return cm


def _save(cm: CompletionModel, opt: torch.optim.Optimizer, losses: list[float], out: Path) -> None:
    save(cm, out / "checkpoint")
    tmp = out / ".train_state.pt.partial"
    torch.save({"optimizer": opt.state_dict(), "losses": losses, "step": cm.step}, tmp)
    tmp.replace(out / "train_state.pt")
    (out / "log.jsonl").write_text("".join(json.dumps({"step": i + 1, "loss": v}) + "\n" for i, v in enumerate(losses)))
    loss_plot(losses, out / "loss.png")
