"""How closely a trained Diffusion Policy predicts the demos of a dataset, open loop: its own
training demos, or held-out demos it never saw (``benchmarks/heldout_gap.py``).

A policy that fits its demos and does not generalise shows a held-out figure far above its
own-demo one; a policy that underfits shows both high. Two figures per dataset, on ``frames``
frames spread evenly over its episodes and read exactly as training read them
(``LeRobotDataset`` at the policy's delta indices, the policy's action layout, the object
state when the run reads it):

- ``loss``: the denoising loss (``DiffusionPolicy.forward``, the training objective, on the
  run's EMA weights), frame ``k`` of every dataset under the same seeded noise and timesteps, so
  two datasets' figures differ by their frames only;
- ``position_error_m``: the sampled chunk (the run's own sampler, as ``policy eval`` uses it)
  against the demo's chunk, the end-effector position error of each of its
  ``n_action_steps`` actions (metres, world frame), as a median and range over the frames.
"""

from __future__ import annotations

import json
import os
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.errors import InputError

STATE_KEY = "observation.state"


@dataclass(frozen=True)
class Fit:
    """Attributes:
        dataset: the dataset's folder; episodes, frames: how many it has, and how many were read.
        loss: the mean denoising loss over the frames (normalised units, the training loss's).
        position_error_m: (min, median, max) over the frames of the mean end-effector position
            error of a sampled chunk against the demo's (metres); ``None`` for joint-space actions.
    """

    dataset: str
    episodes: int
    frames: int
    loss: float
    position_error_m: tuple[float, float, float] | None

    def to_dict(self) -> dict:
        err = None if self.position_error_m is None else [round(v, 4) for v in self.position_error_m]
        return {"dataset": self.dataset, "episodes": self.episodes, "frames": self.frames,
                "loss": round(self.loss, 5), "position_error_m": err}


def policy_dataset(policy, meta: dict, root: Path):
    """The dataset at ``root`` as the run's training read it: a ``ReencodedDataset`` (with the
    object state when the run reads it); an ``InputError`` naming ``root`` when its actions are
    not in the run's dataset layout or it is not a LeRobot dataset."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from r2rdreamer.io import open_dataset
    from r2rdreamer.policy.actions import PolicyActions, ReencodedDataset
    from r2rdreamer.policy.models import delta_timestamps
    from r2rdreamer.policy.object_state import WithObjectState, episode_object_states

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise InputError("not a LeRobot dataset (no meta/info.json)", str(root))
    images = meta.get("images", True)
    features = json.loads((root / "meta" / "info.json").read_text()).get("features", {})
    if images and meta["camera_key"] not in features:
        cameras = sorted(k for k in features if k.startswith("observation.images.")) or "none"
        raise InputError(f"has no {meta['camera_key']} (the run's camera); its cameras: {cameras}", str(root))
    spec = open_dataset(root).episode(0).action_spec
    if spec.to_dict() != meta["action_spec"]:
        raise InputError(f"its actions are {spec.to_dict()}, the run was trained on {meta['action_spec']}", str(root))
    actions = PolicyActions.make(spec, meta["config"]["rotation"])
    keys = [STATE_KEY] + ([meta["camera_key"]] if images else [])
    deltas = delta_timestamps(policy.config, dict.fromkeys(keys), meta["fps"])
    data = ReencodedDataset(LeRobotDataset(f"local/{root.name}", root=root, delta_timestamps=deltas,
                                           video_backend="pyav"), actions)
    if meta.get("object_state"):
        states = episode_object_states(root)
        if states.task != meta["object_state"]["task"]:
            raise InputError(f"its demos are of task {states.task!r}, the run's of {meta['object_state']['task']!r}",
                             str(root))
        data = WithObjectState(data, states, policy.config.n_obs_steps)
    return data


def spread_frames(n_items: int, frames: int) -> np.ndarray:
    """``(min(frames, n_items),)`` item indices spread evenly from the first to the last."""
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    return np.unique(np.linspace(0, n_items - 1, min(frames, n_items)).round().astype(int))


def observations(policy, b: dict) -> dict:
    """The observation part of a pre-processed batch ``b``, its cameras stacked under
    ``observation.images`` ``(B, n_obs_steps, n_cameras, 3, H, W)`` as the policy's sampler takes
    them (no stack for a policy without cameras)."""
    from lerobot.utils.constants import OBS_IMAGES

    obs = {k: v for k, v in b.items() if k.startswith("observation")}
    if policy.config.image_features:
        obs[OBS_IMAGES] = torch.stack([obs[k] for k in policy.config.image_features], dim=-4)
    return obs


def chunk_positions(post, normalised: torch.Tensor, spec: ActionSpec) -> np.ndarray:
    """``(B, S, 3)`` end-effector positions (metres) of action chunks ``(B, S, D)`` in the
    policy's normalised units."""
    B, S, D = normalised.shape
    raw = post(normalised.reshape(B * S, D)).detach().cpu().numpy()
    T, _ = spec.decode(raw)
    return T[:, :3, 3].reshape(B, S, 3)


def read_batches(data, frames: int, batch: int) -> list[dict]:
    """``frames`` items of ``data`` spread over it (``spread_frames``), collated in batches of
    ``batch``, as the policy's pre-processor takes them."""
    idx = spread_frames(len(data), frames)
    return [torch.utils.data.default_collate([data[int(i)] for i in idx[lo:lo + batch]])
            for lo in range(0, len(idx), batch)]


def mean_loss(policy, pre, batches: list[dict], seed: int) -> float:
    """The mean denoising loss over ``batches`` (per frame), batch ``j`` under ``torch.manual_seed(seed + j)``."""
    total, count = 0.0, 0
    with torch.no_grad():
        for j, items in enumerate(batches):
            torch.manual_seed(seed + j)
            loss, _ = policy.forward(pre(dict(items)))
            total, count = total + float(loss) * len(items["action"]), count + len(items["action"])
    return total / count


def sampled_position_errors(policy, pre, post, batches: list[dict], spec: ActionSpec, seed: int) -> list[float]:
    """Per frame, the mean end-effector position error (metres) of a sampled chunk against the
    demo's over its ``n_action_steps`` actions; batch ``j`` samples under ``seed + j``."""
    start, steps = policy.config.n_obs_steps - 1, policy.config.n_action_steps
    errors = []
    with torch.no_grad():
        for j, items in enumerate(batches):
            b = pre(dict(items))
            torch.manual_seed(seed + j)
            sampled = policy.diffusion.generate_actions(observations(policy, b))
            demo = b["action"][:, start:start + steps]
            gap = chunk_positions(post, sampled, spec) - chunk_positions(post, demo, spec)
            errors.extend(np.linalg.norm(gap, axis=-1).mean(axis=1).tolist())
    return errors


def fit(policy, pre, post, meta: dict, root: Path, frames: int = 256, batch: int = 32, seed: int = 0) -> Fit:
    """How closely ``policy`` (a ``load_run`` policy, in eval mode) predicts the demos at ``root``
    on ``frames`` frames spread over it (``policy_dataset``); batch ``j`` draws its noise from
    ``seed + j`` for the loss and ``seed + j + 1_000_003`` for sampling."""
    data = policy_dataset(policy, meta, root)
    batches = read_batches(data, frames, batch)
    spec = ActionSpec.from_dict(meta["policy_action_spec"])
    err = None
    if spec.kind == "ee_pose_absolute":
        errors = sampled_position_errors(policy, pre, post, batches, spec, seed + 1_000_003)
        err = (float(np.min(errors)), float(np.median(errors)), float(np.max(errors)))
    n = sum(len(b["action"]) for b in batches)
    return Fit(str(root), int(data.base.meta.total_episodes), n, mean_loss(policy, pre, batches, seed), err)


class HeldOutLoss:
    """The denoising loss of a policy in training on held-out frames (``policy train --val``).

    ``frames`` frames spread over the dataset at ``root`` are read once (at 128x128 with two
    observation frames, about 0.4 MB each) and scored on the EMA weights when given (what the
    run is saved as), in eval mode (the centre crop), under seeds of their own: the
    training's random draws and weights are the same with or without it.
    """

    def __init__(self, policy, meta: dict, root: Path, frames: int = 256, batch: int = 32, seed: int = 0) -> None:
        data = policy_dataset(policy, meta, root)
        self.batches = read_batches(data, frames, batch)
        self.root, self.seed = str(root), seed
        self.episodes = int(data.base.meta.total_episodes)
        self.frames = sum(len(b["action"]) for b in self.batches)

    def __call__(self, policy, pre, ema=None) -> float:
        cuda = list(range(torch.cuda.device_count())) if torch.cuda.is_initialized() else []
        with torch.random.fork_rng(devices=cuda), (ema.applied(policy) if ema is not None else nullcontext()):
            was = policy.training
            policy.eval()
            try:
                return mean_loss(policy, pre, self.batches, self.seed)
            finally:
                policy.train(was)

    def summary(self) -> dict:
        return {"dataset": self.root, "episodes": self.episodes, "frames": self.frames, "seed": self.seed}


class BestHeldOut:
    """The lowest held-out loss of a training so far (``PolicyTrainConfig.patience`` and
    ``keep_best``): the step that scored it, how many scores since have not lowered it, and, with
    ``keep``, a copy of the weights that scored it (the tensors the run is saved from: the EMA's,
    or the model's own floating-point ones)."""

    def __init__(self, patience: int = 0, keep: bool = False) -> None:
        self.patience, self.keep = patience, keep
        self.step: int | None = None
        self.loss, self.since = float("inf"), 0
        self.weights: list[torch.Tensor] | None = None

    def offer(self, step: int, loss: float, weights: list[torch.Tensor]) -> bool:
        """Count the score at ``step``; returns whether it is the lowest so far (a tie is not)."""
        if loss < self.loss:
            self.step, self.loss, self.since = step, loss, 0
            if self.keep:
                self.weights = [w.detach().clone() for w in weights]
            return True
        self.since += 1
        return False

    @property
    def exhausted(self) -> bool:
        """Whether ``patience`` scores in a row have not lowered the lowest (never with 0)."""
        return self.patience > 0 and self.since >= self.patience

    def state(self) -> dict:
        """What a checkpoint keeps of it (``load`` takes it back)."""
        return {"step": self.step, "loss": self.loss, "since": self.since, "weights": self.weights}

    def load(self, state: dict) -> None:
        self.step, self.loss, self.since, self.weights = state["step"], state["loss"], state["since"], state["weights"]

    def summary(self) -> dict:
        return {"lowest_step": self.step, "lowest_loss": self.loss if self.step is not None else None,
                "patience": self.patience, "kept_step": self.step if self.keep else None}

