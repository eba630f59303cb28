"""An auxiliary teacher for Diffusion Policy's image encoder: where the task's objects start.

The denoising loss teaches the encoder where the objects are only through the action chunks it
helps predict, a weak and noisy signal; a linear probe on the same encoder, trained on where the
objects are, finds them several times more precisely from the same scenes
(``benchmarks/localisation_probe.py``). With ``object_loss`` > 0, ``policy train`` adds that
regression to the policy's loss: a linear head on the encoder's per-image features predicts
every task object's initial world-frame (x, y), standardised over the dataset's episodes, on the
observation frames before the episode's first grasp (after it, an object may have moved). The
head is dropped after training: the saved policy is lerobot's ``DiffusionPolicy`` as before.

The targets come from the episodes' simulator provenance (an augmented episode's with its edit
applied), so every cell of the simulator's protocol gets them from its own demos the same way;
look-alike objects are labelled by world y (``Task.by_position``), as an image can tell them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from r2rdreamer.core.actions import gripper_closed
from r2rdreamer.core.errors import InputError


@dataclass(frozen=True)
class ObjectTargets:
    """Attributes:
        names: the task's objects, in the order of the targets' (x, y) pairs.
        targets: ``(E, 2 * len(names))`` float32, each episode's standardised initial (x, y).
        mean, std: ``(2 * len(names),)`` metres, the standardisation.
        grasp_frame: ``(E,)`` each episode's first frame whose gripper command closes (its
            length when it never does): frames before it get the loss.
    """

    names: tuple[str, ...]
    targets: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    grasp_frame: np.ndarray

    def summary(self) -> dict:
        """What ``run.json`` keeps of them."""
        return {"objects": list(self.names), "mean_m": self.mean.round(4).tolist(), "std_m": self.std.round(4).tolist(),
                "frames_before_grasp": int(self.grasp_frame.sum())}


def first_grasp(gripper: np.ndarray) -> int:
    """The first frame of an episode whose ``gripper`` command ``(T,)`` closes, or ``T``."""
    closed = np.flatnonzero(gripper_closed(gripper))
    return int(closed[0]) if closed.size else int(np.asarray(gripper).size)


def sim_start(episode, index: int, dataset: Path, needed_by: str):
    """The ``StartState`` (``r2rdreamer.sim.provenance``) of episode ``index`` of ``dataset``; an
    ``InputError`` naming the dataset when it has no simulator provenance (``needed_by``, the
    setting that asked, needs every episode's initial object poses)."""
    from r2rdreamer.sim.provenance import has_sim_block, start_state

    if not has_sim_block(episode.provenance.extra):
        raise InputError(f"episode {index} has no simulator provenance: {needed_by} needs every episode's initial "
                         "object poses", str(dataset))
    return start_state(episode)


def one_task(starts: list, dataset: Path, needed_by: str) -> list:
    """``starts``, refused with an ``InputError`` naming the dataset when they are of several tasks."""
    tasks = sorted({s.task for s in starts})
    if len(tasks) > 1:
        raise InputError(f"episodes of several tasks ({', '.join(tasks)}): {needed_by} needs one task's objects",
                         str(dataset))
    return starts


def sim_starts(dataset: Path, needed_by: str) -> list:
    """Every episode's ``StartState`` of a dataset of one task (``sim_start``, ``one_task``)."""
    from r2rdreamer.io import open_dataset

    reader = open_dataset(Path(dataset))
    return one_task([sim_start(reader.episode(i), i, dataset, needed_by) for i in range(len(reader))], dataset,
                    needed_by)


def object_targets(dataset: Path) -> ObjectTargets:
    """The targets of a LeRobot dataset whose every episode has simulator provenance and a
    gripper column in its actions; an ``InputError`` naming the dataset otherwise
    (``object_loss`` needs to know where the objects start, which only a simulator's record or
    an augmentation of one says, and when the first grasp may move one)."""
    from r2rdreamer.io import open_dataset
    from r2rdreamer.sim.tasks import make_task

    reader = open_dataset(Path(dataset))
    starts, grasp = [], []
    for i in range(len(reader)):  # one pass: each episode read once
        episode = reader.episode(i)
        starts.append(sim_start(episode, i, dataset, "object_loss"))
        if episode.action_spec.kind == "unspecified" or not episode.action_spec.gripper:
            raise InputError(f"episode {i}'s actions have no gripper column: object_loss counts the frames "
                             "before the first grasp", str(dataset))
        grasp.append(first_grasp(episode.actions[:, -1]))
    one_task(starts, dataset, "object_loss")
    task = make_task(starts[0].task)
    names = tuple(o.name for o in task.objects)
    xy = np.array([[v for n in names for v in task.by_position(s.poses)[n][:2, 3]] for s in starts])
    mean, std = xy.mean(0), np.maximum(xy.std(0), 1e-3)  # a fixed object (std 0) is not blown up
    return ObjectTargets(names, ((xy - mean) / std).astype(np.float32), mean, std, np.asarray(grasp, dtype=np.int64))


class ObjectHead(torch.nn.Module):
    """A linear map from the image encoder's features ``(*, D)`` to the standardised object
    positions ``(*, 2K)``."""

    def __init__(self, features: int, outputs: int) -> None:
        super().__init__()
        self.linear = torch.nn.Linear(features, outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear(x)


class EncoderTap:
    """Keeps the last output of ``module`` (a forward hook), for a loss on what it computed
    inside the policy's own forward pass, without running it twice."""

    def __init__(self, module: torch.nn.Module) -> None:
        self.output: torch.Tensor | None = None
        self._handle = module.register_forward_hook(self._keep)

    def _keep(self, module, args, output) -> None:
        self.output = output

    def close(self) -> None:
        self._handle.remove()


def object_loss(features: torch.Tensor, head: ObjectHead, targets: ObjectTargets, episode: torch.Tensor,
                frame: torch.Tensor, offsets: list[int]) -> torch.Tensor:
    """Mean squared error of ``head`` on the observation frames before their episode's first grasp.

    ``features``: ``(B * S, D)``, the encoder's output for the batch's ``S`` observation frames per
    sample (sample-major, as Diffusion Policy stacks them; one camera); ``episode``, ``frame``:
    ``(B,)`` each sample's episode and current frame; ``offsets``: the ``S`` observation frames'
    offsets from the current one (lerobot's ``observation_delta_indices``; lerobot repeats an
    episode's first frame for offsets before it). 0 when no frame qualifies."""
    b, s = episode.shape[0], len(offsets)
    if features.shape[0] != b * s:
        raise ValueError(f"features {tuple(features.shape)} do not hold {s} frames of {b} samples")
    at = (frame[:, None] + torch.as_tensor(offsets)[None, :]).clamp(min=0)  # (B, S)
    grasp = torch.as_tensor(targets.grasp_frame)[episode]  # (B,)
    keep = (at < grasp[:, None]).reshape(-1).to(features.device)
    if not bool(keep.any()):
        return features.sum() * 0.0
    truth = torch.as_tensor(targets.targets)[episode].repeat_interleave(s, dim=0).to(features.device)
    return torch.nn.functional.mse_loss(head(features[keep]), truth[keep])


class ObjectTeacher:
    """The auxiliary loss inside ``policy train``: the targets, the head (trained by the policy's
    optimiser, in a parameter group of its own) and the tap on the policy's image encoder."""

    def __init__(self, targets: ObjectTargets, head: ObjectHead, encoder: torch.nn.Module, weight: float,
                 offsets: list[int]) -> None:
        self.targets, self.head, self.weight, self.offsets = targets, head, weight, offsets
        self.tap = EncoderTap(encoder)
        self.losses: list[float] = []

    @classmethod
    def make(cls, targets: ObjectTargets, policy, optimizer: torch.optim.Optimizer, weight: float) -> "ObjectTeacher":
        """For lerobot's ``DiffusionPolicy`` on one camera (``policy train`` trains on one)."""
        encoder = policy.diffusion.rgb_encoder  # one per camera (lerobot's default), or one shared
        if isinstance(encoder, torch.nn.ModuleList):
            if len(encoder) != 1:
                raise InputError(f"object_loss needs a policy of one camera, this one has {len(encoder)}",
                                 "object_loss")
            encoder = encoder[0]
        device = next(policy.parameters()).device
        head = ObjectHead(encoder.feature_dim, targets.targets.shape[1]).to(device)
        group = dict(optimizer.param_groups[0])
        group.update(params=list(head.parameters()))
        optimizer.add_param_group(group)
        return cls(targets, head, encoder, weight, list(policy.config.observation_delta_indices))

    def bundle(self, policy: torch.nn.Module) -> torch.nn.Module:
        """The policy and the head as one module: what a training checkpoint saves and restores."""
        return torch.nn.ModuleDict({"policy": policy, "object_head": self.head})

    def loss(self, batch: dict) -> torch.Tensor:
        """``weight`` x the object loss on what the encoder computed in the last policy forward;
        ``batch``: the loader's batch (its ``episode_index`` and ``frame_index``)."""
        if self.tap.output is None:
            raise RuntimeError("the policy's forward pass did not run its image encoder")
        value = object_loss(self.tap.output, self.head, self.targets, batch["episode_index"].long().cpu(),
                            batch["frame_index"].long().cpu(), self.offsets)
        self.tap.output = None
        self.losses.append(float(value.detach()))
        return self.weight * value

    def summary(self) -> dict:
        """The targets' summary, the weight and the mean loss over this process's last 500 steps."""
        tail = self.losses[-500:]
        return {**self.targets.summary(), "weight": self.weight,
                "final_object_loss": round(float(np.mean(tail)), 5) if tail else None}

    def close(self) -> None:
        self.tap.close()
