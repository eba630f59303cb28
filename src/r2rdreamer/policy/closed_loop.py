"""The closed loop of ``policy eval``: trials stepped in lockstep blocks, the policy asked once
per control step for the whole block.

A Diffusion Policy's chunk costs ``STEPS`` network passes whatever the batch, and on a CPU a
batch of eight costs about twice a batch of one, so a block of trials run together is several
times cheaper per trial than the same trials one after another. Each trial keeps its own noise
(``sampler.per_trial_noise``): trial ``i`` draws from a generator seeded ``seed + i``, and a
block of one reproduces the sequential rollout exactly. Blocks are fixed by the trial indices
and ``batch`` alone (consecutive runs of ``batch`` trials), so the same run, seed and ``batch``
give the same report in any number of worker processes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from r2rdreamer.core.actions import gripper_closed
from r2rdreamer.policy.object_state import OBJECT_STATE_KEY, object_state
from r2rdreamer.policy.sampler import per_trial_noise

MOVED_M = 0.03  # an object counts as moved / lifted past this distance from its start (m)
STAGE_EVERY = 10  # control steps between checks of the success and the task's stages


@dataclass(frozen=True)
class Trial:
    """One rollout. ``moved``: objects whose final position is more than ``MOVED_M`` from their
    start; ``lifted``: objects that rose more than ``MOVED_M`` above their start at some step
    (a task-independent sign that the policy interacted with them); ``stages``: the task's
    sub-goals that held at some check (``Task.stages``, in the task's order); ``ee_end``: the end
    effector's final position in the world frame (m); ``first_close``: its position when the
    gripper was first commanded closed (empty when it never was), and ``grasp_error_m`` that
    position's distance from the task's expert's first grasp in the same configuration (m; None
    when it never closed): where the first pick of a task goes wrong, in every trial;
    ``grasp_offset``: that position minus the expert's, ``(dx, dy, dz)`` in the world frame (m;
    empty when it never closed), which tells a miss beside the object from a close too high."""

    index: int
    success: bool
    reason: str
    steps: int
    moved: tuple[str, ...] = ()
    lifted: tuple[str, ...] = ()
    stages: tuple[str, ...] = ()
    ee_end: tuple[float, ...] = ()
    first_close: tuple[float, ...] = ()
    grasp_error_m: float | None = None
    grasp_offset: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        return {"index": self.index, "success": self.success, "reason": self.reason, "steps": self.steps,
                "moved": list(self.moved), "lifted": list(self.lifted), "stages": list(self.stages),
                "ee_end": list(self.ee_end), "first_close": list(self.first_close),
                "grasp_error_m": self.grasp_error_m, "grasp_offset_m": list(self.grasp_offset)}


def expert_first_grasp(task, poses: dict[str, np.ndarray], T_world_ee_start: np.ndarray) -> np.ndarray:
    """The world position ``(3,)`` (m) where ``task``'s scripted expert first closes the gripper
    in the configuration ``poses`` (the first closing waypoint of ``Task.expert``)."""
    for wp in task.expert(poses, T_world_ee_start):
        if gripper_closed(wp.gripper):
            return np.asarray(wp.T_world_ee, dtype=np.float64)[:3, 3].copy()
    raise ValueError(f"task {task.name!r}'s expert never closes the gripper")


class Episode:
    """One trial's bookkeeping on its own simulator: reset to ``poses``, the last gripper
    command, how far each object rose, which stages held, and its ``Trial`` once it ends."""

    def __init__(self, env, index: int, poses: dict[str, np.ndarray], frames: list | None,
                 images: bool = True) -> None:
        env.reset(poses)
        self.env, self.index, self.frames, self.gripper = env, index, frames, 0.0
        self.render = images or frames is not None  # a policy without images renders only for a video
        self.start = {k: T[:3, 3].copy() for k, T in env.object_poses().items()}
        self.rise = dict.fromkeys(self.start, 0.0)
        self.reached = dict.fromkeys(env.stages(), False)
        self.result: Trial | None = None
        self.last: tuple[np.ndarray, np.ndarray] | None = None  # (rgb, state) of the last observation
        self.expert_grasp = expert_first_grasp(env.task, poses, env.T_world_ee())
        self.first_close: np.ndarray | None = None

    def observe(self, camera: str) -> tuple[np.ndarray | None, np.ndarray]:
        """The camera's RGB ``(H, W, 3) uint8`` (None when nothing needs it) and the state (joints +
        last gripper command, ``(8,) float32``); a finished trial repeats its last observation
        without rendering."""
        if self.result is None or self.last is None:
            rgb = self.env.observe(with_depth=False, with_masks=False)[camera][0] if self.render else None
            if self.frames is not None and self.result is None:
                self.frames.append(rgb)
            self.last = rgb, np.concatenate([self.env.joint_positions(), [self.gripper]]).astype(np.float32)
        return self.last

    def act(self, T_world_ee: np.ndarray, gripper: float | None, step: int) -> None:
        """Execute one decoded action (``gripper`` None: the action has no gripper, keep it
        open), then check the stages and success every ``STAGE_EVERY`` steps."""
        self.gripper = float(np.clip(gripper, 0.0, 1.0)) if gripper is not None else 0.0
        self.env.step(T_world_ee, self.gripper)
        if self.first_close is None and gripper_closed(self.gripper):
            self.first_close = self.env.T_world_ee()[:3, 3].copy()
        for k, T_obj in self.env.object_poses().items():
            self.rise[k] = max(self.rise[k], float(T_obj[2, 3] - self.start[k][2]))
        if step % STAGE_EVERY == STAGE_EVERY - 1:
            self._check_stages()
            if not gripper_closed(self.gripper) and self.env.success()[0]:  # solved, and the object let go
                self._finish(True, "solved", step + 1)

    def end(self, limit: int) -> Trial:
        """The trial's outcome: the one it reached, or the task's own check after ``limit`` steps."""
        if self.result is None:
            self._finish(*self.env.success(), limit)
        return self.result

    def _check_stages(self) -> None:
        for name, holds in self.env.stages().items():
            self.reached[name] |= holds

    def _finish(self, success: bool, reason: str, steps: int) -> None:
        self._check_stages()
        end = self.env.object_poses()
        moved = tuple(k for k in self.start if np.linalg.norm(end[k][:3, 3] - self.start[k]) > MOVED_M)
        lifted = tuple(k for k in self.start if self.rise[k] > MOVED_M)
        closed = () if self.first_close is None else tuple(round(float(v), 5) for v in self.first_close)
        miss = None if self.first_close is None else self.first_close - self.expert_grasp
        offset = () if miss is None else tuple(round(float(v), 5) for v in miss)
        error = None if miss is None else round(float(np.linalg.norm(miss)), 5)
        self.result = Trial(self.index, bool(success), reason, steps, moved, lifted,
                            tuple(k for k, v in self.reached.items() if v),
                            tuple(round(float(v), 5) for v in self.env.T_world_ee()[:3, 3]), closed, error, offset)


def policy_actions(policy, pre, post, spec, meta, observations: list[tuple[np.ndarray | None, np.ndarray]],
                   objects: list[np.ndarray] | None = None):
    """Ask the policy for one action per observation (a batch, one row per trial; ``objects``: each
    trial's object state, for a policy that reads one); returns the commanded
    ``T_world_ee (B, 4, 4)`` and gripper commands ``(B,)`` (None without a gripper)."""
    obs = {"observation.state": torch.from_numpy(np.stack([s for _, s in observations])),
           "task": [meta["instruction"]] * len(observations)}
    if meta.get("images", True):
        images = np.stack([rgb for rgb, _ in observations])
        obs[meta["camera_key"]] = torch.from_numpy(images).permute(0, 3, 1, 2).float() / 255.0
    if objects is not None:
        obs[OBJECT_STATE_KEY] = torch.from_numpy(np.stack(objects))
    with torch.inference_mode():
        action = post(policy.select_action(pre(obs)))
    return spec.decode(action.reshape(len(observations), -1).cpu().numpy())


def run_block(envs: list, policy, pre, post, spec, meta: dict, camera: str,
              jobs: list[tuple[int, dict]], limit: int, seed: int,
              frames: dict[int, list] | None = None) -> list[Trial]:
    """Roll the trials ``jobs`` (index, initial object poses) out together, trial ``i`` on
    ``envs[k]`` (its position ``k`` in the block) and drawing the policy's noise from
    ``seed + i``, for at most ``limit`` control steps; ``frames[i]`` (when given) collects trial
    ``i``'s observed frames. Returns the trials in the order of ``jobs``."""
    frames = frames or {}
    episodes = [Episode(env, i, poses, frames.get(i), meta.get("images", True)) for env, (i, poses) in zip(envs, jobs)]
    # the policy's object state (``object_state``) of each trial's configuration, if it reads one
    objects = None if not meta.get("object_state") else [object_state(env.task, poses)
                                                         for env, (_, poses) in zip(envs, jobs)]
    torch.manual_seed(seed + jobs[0][0])  # a policy that draws from the global generator (pi0, batch of one)
    generators = [torch.Generator().manual_seed(seed + i) for i, _ in jobs]
    policy.reset()
    with per_trial_noise(policy, generators):
        for step in range(limit):
            if all(e.result is not None for e in episodes):
                break
            T, g = policy_actions(policy, pre, post, spec, meta, [e.observe(camera) for e in episodes], objects)
            for k, e in enumerate(episodes):
                if e.result is None:
                    e.act(T[k], None if g is None else g[k], step)
    return [e.end(limit) for e in episodes]
