"""The judge: replay an episode's actions open-loop from its recorded initial state and check success."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from r2rdreamer.core.episode import CameraStream, Episode, RobotStream
from r2rdreamer.core.errors import InputError
from r2rdreamer.sim.appearance import Appearance, drifting_light, repaint_arm
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.provenance import StartState, start_state
from r2rdreamer.core.framestore import FrameStore
from r2rdreamer.sim.record import run_episode
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import CameraSpec


@dataclass
class ReplayResult:
    episode_id: str
    task: str
    success: bool
    reason: str
    ik_failures: int
    stages: tuple[str, ...] = ()  # the task's sub-goals that hold at the end (``Task.stages``)

    def to_dict(self) -> dict[str, Any]:
        return {"episode_id": self.episode_id, "task": self.task, "success": self.success, "reason": self.reason,
                "ik_failures": self.ik_failures, "stages": list(self.stages)}


def check_replayable(episode: Episode) -> StartState:
    """The start of an episode the judge can replay (simulator provenance, absolute EE-pose actions)."""
    start = start_state(episode)
    if episode.action_spec.kind != "ee_pose_absolute":
        raise InputError(f"replay needs absolute EE-pose actions, not {episode.action_spec.kind}",
                         f"episode {episode.episode_id}: action_spec")
    return start


def true_cameras(episode: Episode) -> tuple[CameraSpec, ...]:
    """The simulator cameras that film ``episode``: its stated calibration, or the true poses and
    fields of view a recording with a calibration error keeps in its provenance (what a real
    camera sees is the true one, whatever the dataset states)."""
    sim = episode.provenance.extra.get("sim", {}) if episode.provenance else {}
    poses, fovys = sim.get("true_T_world_cam", {}), sim.get("true_fovy_deg", {})
    out = []
    for c in episode.cameras.values():
        spec = CameraSpec.from_calibration(c.name, c.K, c.T_world_cam[0], c.image_size)
        if c.name in poses:
            spec = CameraSpec(c.name, np.asarray(poses[c.name], dtype=np.float64), fovys.get(c.name, spec.fovy_deg))
        out.append(spec)
    return tuple(out)


def recorded_appearance(episode: Episode) -> tuple[Appearance | None, float]:
    """The arm colour and light drift a source was recorded with (``sim record --appearance``),
    and the drift's phase; an augmented episode keeps its source's."""
    sim = episode.provenance.extra.get("sim", {}) if episode.provenance else {}
    look = (sim.get("conditions") or {}).get("appearance")
    if look is None:
        return None, 0.0
    return Appearance.from_dict(look, "provenance.extra.sim.conditions.appearance"), float(sim.get("light_phase", 0.0))


class Judge:
    """Replays episodes; keeps one simulator per (task, cameras, image size, arm colour)."""

    def __init__(self) -> None:
        self._envs: dict[tuple, TabletopEnv] = {}

    def env(self, task_name: str, episode: Episode | None) -> TabletopEnv:
        cameras: tuple[CameraSpec, ...] = ()
        size, look = None, None
        if episode is not None:
            size = next(iter(episode.cameras.values())).image_size
            cameras = true_cameras(episode)
            look = recorded_appearance(episode)[0]
        key = (task_name, size, tuple((c.name, c.T_world_cam.tobytes(), c.fovy_deg) for c in cameras),
               look.arm_rgba if look else None)
        if key not in self._envs:
            task = make_task(task_name)
            env = TabletopEnv(task, cameras, size) if cameras else TabletopEnv(task, size=None)
            if look is not None:
                repaint_arm(env.world, look.arm_rgba)
            self._envs[key] = env
        return self._envs[key]

    def replay(self, episode: Episode, render: bool = False) -> tuple[ReplayResult, Episode | None, FrameStore | None]:
        """Run ``episode``'s actions; with ``render`` also return the ground-truth frames as an
        episode, filmed by the true cameras under the source's recorded appearance."""
        start = check_replayable(episode)
        if render and any(not c.has_calibration or not c.is_static for c in episode.cameras.values()):
            raise InputError("rendering ground truth needs static, calibrated cameras", f"episode {episode.episode_id}")
        env = self.env(start.task, episode if render else None)
        poses, q_start = start.poses, start.q_start
        missing = [o.name for o in env.task.objects if o.name not in poses]
        if missing:
            raise InputError(f"no initial pose for object {missing[0]!r}", f"episode {episode.episode_id}: provenance")
        commands, grippers = episode.action_spec.decode(episode.actions)
        store = FrameStore(list(env.renderers), len(commands), env.size) if render else None
        look, phase = recorded_appearance(episode)
        if render and look is not None:
            with drifting_light(env.world.model, look, len(commands), phase) as light:
                q, ee, grip, ok, reason, ik_failures, stages = self._run(env, poses, q_start, commands, grippers,
                                                                         store, light)
        else:
            q, ee, grip, ok, reason, ik_failures, stages = self._run(env, poses, q_start, commands, grippers, store)
        result = ReplayResult(episode.episode_id, start.task, ok, reason, ik_failures, stages)
        truth = None
        if store is not None:
            cameras = {n: CameraStream(n, store.frames(n, "rgb"), c.K, c.T_world_cam, store.frames(n, "depth"),
                                       store.frames(n, "masks")) for n, c in episode.cameras.items()}
            truth = replace(episode, cameras=cameras, robot=RobotStream(episode.robot.description, q, ee, grip))
        return result, truth, store

    def _run(self, env: TabletopEnv, poses: dict[str, np.ndarray], q_start: np.ndarray, commands: np.ndarray,
             grippers: np.ndarray, store: FrameStore | None, light=None):
        env.reset(poses, q_start)
        q, ee, grip, ik_failures = run_episode(env, commands, grippers, store, light=light)
        ok, reason = env.success()
        stages = tuple(name for name, holds in env.stages().items() if holds)
        return q, ee, grip, ok, reason, ik_failures, stages

    def replay_commands(self, task_name: str, poses: dict[str, np.ndarray], q_start: np.ndarray,
                        commands: np.ndarray, grippers: np.ndarray, episode_id: str = "") -> ReplayResult:
        """Run absolute EE-pose commands ``(T, 4, 4)`` / gripper ``(T,)`` from initial object poses
        ``{name: T_world_obj}`` and joints ``q_start``, without rendering."""
        env = self.env(task_name, None)
        q0 = np.asarray(q_start, dtype=np.float64)
        *_, ok, reason, ik_failures, stages = self._run(env, poses, q0, commands, grippers, None)
        return ReplayResult(episode_id, task_name, ok, reason, ik_failures, stages)


def report(results: list[ReplayResult]) -> dict[str, Any]:
    n = len(results)
    wins = sum(r.success for r in results)
    stages: dict[str, int] = {}
    for r in results:
        for name in r.stages:
            stages[name] = stages.get(name, 0) + 1
    return {"episodes": n, "successes": wins, "success_rate": wins / n if n else 0.0, "stages": stages,
            "per_episode": [r.to_dict() for r in results]}
