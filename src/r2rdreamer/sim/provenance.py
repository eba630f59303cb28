"""The simulator's provenance block, written by ``sim record`` and read by the judge.

A recorded episode carries ``extra["sim"]``: the task and its revision, the initial object poses
``{name: T_world_obj (4, 4)}`` and the robot's start joints. An augmented episode keeps its
source's block unchanged and adds the pipeline's own, simulator-agnostic record of the edit
(``extra["augment"]["start"]``: a world-frame transform per object, applied on the left to the
recorded initial pose, and the edited start joints). ``start_state`` composes the two, so the
pipeline never writes simulator keys and the simulator never reads the plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from r2rdreamer.core.episode import Episode, Provenance
from r2rdreamer.core.errors import InputError
from r2rdreamer.sim.world import HOME_Q

KEY = "sim"


def sim_provenance(task_name: str, poses: dict[str, np.ndarray], q_start: np.ndarray, seed: int | None,
                   attempt: int | None = None, source_episode: str | None = None,
                   task_revision: int = 1) -> Provenance:
    """Provenance with the judge's block: task (and its ``Task.revision``), initial object
    poses and robot start."""
    extra = {KEY: {"task": task_name, "task_revision": int(task_revision), "q_start": np.asarray(q_start).tolist(),
                   "attempt": attempt, "initial_object_poses": {k: np.asarray(v).tolist() for k, v in poses.items()}}}
    return Provenance(source="r2rdreamer.sim", source_episode=source_episode, seed=seed, extra=extra)


def task_revision(extra: dict[str, Any]) -> int:
    """The task revision a recorded (or augmented) episode's block was written under; 1 for a
    block written before revisions were recorded."""
    block = extra.get(KEY)
    return int(block.get("task_revision", 1)) if isinstance(block, dict) else 1


@dataclass(frozen=True)
class StartState:
    """Where an episode starts in the simulator: ``task``, ``poses {name: T_world_obj (4, 4)}``
    (metres) and the arm's ``q_start (7,)`` (radians)."""

    task: str
    poses: dict[str, np.ndarray]
    q_start: np.ndarray


def has_sim_block(extra: dict[str, Any]) -> bool:
    block = extra.get(KEY)
    return isinstance(block, dict) and "initial_object_poses" in block and "task" in block


def start_state(episode: Episode) -> StartState:
    """The episode's start: the recorded block, with an augmented episode's edit applied.
    Raises ``InputError`` naming the episode when it has no simulator provenance or a
    malformed one."""
    where = f"episode {episode.episode_id}: provenance"
    extra = episode.provenance.extra
    if not has_sim_block(extra):
        raise InputError("has no simulator provenance (task and initial object poses); only datasets recorded "
                         "with `r2rdreamer sim record`, or augmented from one, can be replayed",
                         f"episode {episode.episode_id}")
    block = extra[KEY]
    try:
        poses = {k: np.asarray(v, dtype=np.float64).reshape(4, 4) for k, v in block["initial_object_poses"].items()}
        q = block.get("q_start")
        q_start = HOME_Q.copy() if q is None else np.asarray(q, dtype=np.float64)
        edit = (extra.get("augment") or {}).get("start")
        if edit:
            for name, T in edit["object_transforms"].items():
                if name in poses:
                    poses[name] = np.asarray(T, dtype=np.float64).reshape(4, 4) @ poses[name]
            q_start = np.asarray(edit["q_start"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"malformed simulator start ({type(err).__name__}: {err})", where) from None
    if q_start.shape != HOME_Q.shape:
        raise InputError(f"q_start has {q_start.size} joints, the Panda has {HOME_Q.size}", where)
    return StartState(str(block["task"]), poses, q_start)
