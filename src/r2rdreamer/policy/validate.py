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

import os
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
    spec = open_dataset(root).episode(0).action_spec
    if spec.to_dict() != meta["action_spec"]:
        raise InputError(f"its actions are {spec.to_dict()}, the run was trained on {meta['action_spec']}", str(root))
    actions = PolicyActions.make(spec, meta["config"]["rotation"])
    keys = [STATE_KEY] + ([meta["camera_key"]] if meta.get("images", True) else [])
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


def _observations(policy, b: dict) -> dict:
    from lerobot.utils.constants import OBS_IMAGES

    obs = {k: v for k, v in b.items() if k.startswith("observation")}
    if policy.config.image_features:
        obs[OBS_IMAGES] = torch.stack([obs[k] for k in policy.config.image_features], dim=-4)
    return obs


def chunk_positions(policy, post, normalised: torch.Tensor, spec: ActionSpec) -> np.ndarray:
    """``(B, S, 3)`` end-effector positions (metres) of action chunks ``(B, S, D)`` in the
    policy's normalised units."""
    B, S, D = normalised.shape
    raw = post(normalised.reshape(B * S, D)).detach().cpu().numpy()
    T, _ = spec.decode(raw)
    return T[:, :3, 3].reshape(B, S, 3)


def fit(policy, pre, post, meta: dict, root: Path, frames: int = 256, batch: int = 32, seed: int = 0) -> Fit:
    """How closely ``policy`` (a ``load_run`` policy, in eval mode) predicts the demos at ``root``
    on ``frames`` frames spread over it (``policy_dataset``); batch ``j`` draws its noise from
    ``seed + j`` for the loss and ``seed + j + 1_000_003`` for sampling."""
    data = policy_dataset(policy, meta, root)
    idx = spread_frames(len(data), frames)
    spec = ActionSpec.from_dict(meta["policy_action_spec"])
    metric = spec.kind == "ee_pose_absolute"
    start, steps = policy.config.n_obs_steps - 1, policy.config.n_action_steps
    losses, errors = [], []
    for j, lo in enumerate(range(0, len(idx), batch)):
        items = torch.utils.data.default_collate([data[int(i)] for i in idx[lo:lo + batch]])
        b = pre(items)
        with torch.no_grad():
            torch.manual_seed(seed + j)
            loss, _ = policy.forward(b)
            losses.append((float(loss), len(items["action"])))
            if metric:
                torch.manual_seed(seed + j + 1_000_003)
                sampled = policy.diffusion.generate_actions(_observations(policy, b))
                demo = b["action"][:, start:start + steps]
                gap = chunk_positions(policy, post, sampled, spec) - chunk_positions(policy, post, demo, spec)
                errors.extend(np.linalg.norm(gap, axis=-1).mean(axis=1).tolist())
    total = sum(n for _, n in losses)
    err = (float(np.min(errors)), float(np.median(errors)), float(np.max(errors))) if metric else None
    episodes = int(data.base.meta.total_episodes)
    return Fit(str(root), episodes, len(idx), sum(v * n for v, n in losses) / total, err)
