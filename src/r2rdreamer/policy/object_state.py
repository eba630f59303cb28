"""Where the task's objects start, as a low-dimensional policy input (``object_state``).

With ``object_state`` on, ``policy train`` gives Diffusion Policy lerobot's
``observation.environment_state``: every task object's start pose in the world frame as
``(x, y, cos yaw, sin yaw)`` (metres; yaw about world z), objects in the task's order,
look-alikes given out by world y (``Task.by_position``) as an image could tell them. The values
come from each episode's simulator provenance (an augmented episode's with its edit applied)
and ``policy eval`` gives the same of each trial's configuration, so the input is exact: it is
privileged information no camera gives, a ceiling for what locating the objects can buy a
policy trained on the same demos, not a deployable setting.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
import torch

OBJECT_STATE_KEY = "observation.environment_state"
PER_OBJECT = ("x", "y", "cos_yaw", "sin_yaw")


def object_state(task, poses: Mapping[str, np.ndarray]) -> np.ndarray:
    """``(4 K,) float32``: the ``K`` objects of ``task`` at ``poses`` (``{name: T_world_obj (4, 4)}``,
    metres) as ``(x, y, cos yaw, sin yaw)`` each, in ``task.objects``' order, look-alikes by world y."""
    from r2rdreamer.sim.tasks.base import yaw_of

    ranked = task.by_position(dict(poses))
    missing = [o.name for o in task.objects if o.name not in ranked]
    if missing:
        raise ValueError(f"no pose for {', '.join(missing)} of task {task.name!r}")
    rows = []
    for o in task.objects:
        T = np.asarray(ranked[o.name], dtype=np.float64)
        yaw = yaw_of(T)
        rows.append((T[0, 3], T[1, 3], np.cos(yaw), np.sin(yaw)))
    return np.asarray(rows, dtype=np.float32).reshape(-1)


@dataclass(frozen=True)
class EpisodeObjectStates:
    """Attributes:
        task: the datasets' task name; names: its objects, in the values' order.
        values: ``(E, 4 K) float32``, each episode's ``object_state``.
    """

    task: str
    names: tuple[str, ...]
    values: np.ndarray

    def stats(self) -> dict[str, np.ndarray]:
        """The normaliser's statistics (min, max, mean, std, per dimension) over the episodes."""
        v = self.values.astype(np.float64)
        return {"min": v.min(0), "max": v.max(0), "mean": v.mean(0), "std": v.std(0), "count": np.array([len(v)])}

    def summary(self) -> dict:
        """What ``run.json`` keeps: the key, the layout and the task (``policy eval`` rebuilds the input)."""
        return {"key": OBJECT_STATE_KEY, "task": self.task, "objects": list(self.names), "per_object": list(PER_OBJECT)}


def episode_object_states(dataset: Path) -> EpisodeObjectStates:
    """Every episode's ``object_state`` from its simulator provenance; an ``InputError`` naming the
    dataset when an episode has none or the episodes are of different tasks."""
    from r2rdreamer.policy.objects import sim_starts
    from r2rdreamer.sim.tasks import make_task

    starts = sim_starts(Path(dataset), "object_state")
    task = make_task(starts[0].task)
    values = np.stack([object_state(task, s.poses) for s in starts])
    return EpisodeObjectStates(task.name, tuple(o.name for o in task.objects), values)


class WithObjectState:
    """A training dataset whose items also hold ``OBJECT_STATE_KEY``: their episode's object
    state, repeated for each of the ``frames`` observation frames ``(frames, 4 K)`` (the objects'
    start does not change within an episode)."""

    def __init__(self, data, states: EpisodeObjectStates, frames: int) -> None:
        self.data, self.frames = data, frames
        self.base = data.base  # what the training loop's image check reads
        self.values = torch.from_numpy(states.values)

    def __len__(self) -> int:
        return len(self.data)

    def __getitem__(self, i: int) -> dict:
        item = self.data[i]
        row = self.values[int(item["episode_index"])]
        item[OBJECT_STATE_KEY] = row.expand(self.frames, -1).clone()
        return item
