"""Record scripted source demonstrations as a real recorder would: RGB-D, calibration, joints,
EE poses, gripper, actions, language. Simulator state goes only into provenance (for the judge).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.episode import CameraStream, Episode, RobotDescription, RobotStream
from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_BASE_LINK, PANDA_EE_LINK, panda_urdf
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.expert import densify
from r2rdreamer.core.framestore import FrameStore
from r2rdreamer.sim.appearance import drifting_light, repaint_arm
from r2rdreamer.sim.conditions import Conditions
from r2rdreamer.sim.noise import DepthNoise
from r2rdreamer.sim.provenance import sim_provenance
from r2rdreamer.sim.world import HOME_Q

HOLD_STEPS = 5  # commands repeated after the script ends, so the scene settles before the check


@dataclass
class Recording:
    """One recorded demo: the episode (frames in ``store``) and whether the expert succeeded."""

    episode: Episode
    success: bool
    reason: str
    store: FrameStore


def robot_description() -> RobotDescription:
    return RobotDescription("panda", str(panda_urdf()), PANDA_BASE_LINK, PANDA_EE_LINK, PANDA_ARM_JOINTS)


def run_episode(env: TabletopEnv, commands: np.ndarray, grippers: np.ndarray, store: FrameStore | None,
                rng: np.random.Generator | None = None, noise: DepthNoise | None = None,
                light=None):
    """Step ``commands (T, 4, 4)`` / ``grippers (T,)``, rendering frame t before command t.
    ``light``: a callable ``t -> None`` that sets the scene's lighting for frame ``t``.

    Returns joints ``(T, 7)``, measured ``T_world_ee (T, 4, 4)``, commanded gripper ``(T,)`` and the
    number of commands whose IK did not converge.
    """
    n = len(commands)
    q, ee, grip = np.zeros((n, 7)), np.zeros((n, 4, 4)), np.zeros(n)
    ik_failures, current_grip = 0, 0.0
    for t in range(n):
        q[t], ee[t], grip[t] = env.joint_positions(), env.T_world_ee(), current_grip
        if store is not None:
            if light is not None:
                light(t)
            for cam, (rgb, depth, labels) in env.observe().items():
                if noise is not None:
                    depth = noise.apply(depth, rgb, rng)
                store.put(t, cam, "rgb", rgb)
                store.put(t, cam, "depth", depth)
                store.put(t, cam, "masks", labels)
        ik_failures += not env.step(commands[t], grippers[t]).converged
        current_grip = float(grippers[t])
    for _ in range(HOLD_STEPS):
        env.step(commands[-1], grippers[-1])
    return q, ee, grip, ik_failures


def expert_outcome(env: TabletopEnv, poses: dict[str, np.ndarray], q_start: np.ndarray = HOME_Q) -> tuple[bool, str]:
    """Reset to ``poses`` and run the clean scripted expert without rendering a frame: the
    judge's ``(success, reason)``, the same as ``record_demo``'s under clean conditions (frames
    never act on the scene)."""
    env.reset(poses, q_start)
    waypoints = env.task.expert(env.object_poses(), env.T_world_ee())
    run_episode(env, *densify(env.T_world_ee(), 0.0, waypoints, env.task.fps), None)
    return env.success()


def record_demo(env: TabletopEnv, poses: dict[str, np.ndarray], episode_id: str, seed: int, attempt: int = 0,
                conditions: Conditions = Conditions(), q_start: np.ndarray = HOME_Q,
                stated: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> Recording:
    """Reset to ``poses``, run the scripted expert under ``conditions``, and return the recorded
    episode. ``stated``: per camera, the ``(K, T_world_cam)`` the dataset states when they are
    not the true ones (a calibration error; the true ones go to the simulator provenance).
    Every draw is seeded by ``(seed, attempt)``."""
    task = env.task
    env.reset(poses, q_start)
    start = env.object_poses()
    waypoints = task.expert(start, env.T_world_ee())
    human = conditions.human
    if human is not None:
        waypoints = human.waypoints(waypoints, np.random.default_rng([seed, attempt, 3]))
    commands, grippers = densify(env.T_world_ee(), 0.0, waypoints, task.fps)
    if human is not None:
        commands = human.tremor(commands, np.random.default_rng([seed, attempt, 4]))
    store = FrameStore(list(env.renderers), len(commands), env.size)
    rng = np.random.default_rng([seed, attempt, 1])  # depth noise
    look, phase = conditions.appearance, None
    if look is None:
        q, ee, grip, _ = run_episode(env, commands, grippers, store, rng, conditions.noise)
    else:
        repaint_arm(env.world, look.arm_rgba)
        phase = float(np.random.default_rng([seed, attempt, 5]).uniform(0, 2 * np.pi))
        with drifting_light(env.world.model, look, len(commands), phase) as light:
            q, ee, grip, _ = run_episode(env, commands, grippers, store, rng, conditions.noise, light)
    ok, reason = env.success()
    spec = ActionSpec()
    stated = stated or {}
    cameras = {}
    for name, cam in env.world.cameras.items():
        K, T = stated.get(name, (cam.K(*env.size), cam.T_world_cam))
        cameras[name] = CameraStream(name, store.frames(name, "rgb"), K, T, store.frames(name, "depth"),
                                     store.frames(name, "masks"))
    provenance = sim_provenance(task.name, poses, q_start, seed, attempt, task_revision=task.revision)
    if stated:
        provenance.extra["sim"]["true_T_world_cam"] = {n: c.T_world_cam.tolist() for n, c in env.world.cameras.items()}
        provenance.extra["sim"]["true_fovy_deg"] = {n: c.fovy_deg for n, c in env.world.cameras.items()}
    if not conditions.clean:
        provenance.extra["sim"]["conditions"] = conditions.to_dict()
    if phase is not None:
        provenance.extra["sim"]["light_phase"] = phase
    episode = Episode(
        episode_id=episode_id, task=task.instruction, fps=task.fps, cameras=cameras,
        robot=RobotStream(robot_description(), q, ee, grip), actions=spec.encode(commands, grippers), action_spec=spec,
        object_names={o.label: o.name for o in task.objects},
        provenance=provenance,
    )
    return Recording(episode, ok, reason, store)


def demo_seed(seed: int, attempt: int, placement: str = "source") -> list[int]:
    """The seed of the placement drawn for recording attempt ``attempt`` (see ``record_demos``)."""
    return [seed, attempt] if placement == "source" else [seed, attempt, 1]


def record_demos(env: TabletopEnv, num: int, seed: int, conditions: Conditions = Conditions(),
                 max_attempts: int | None = None, failures: list | None = None,
                 placement: str = "source") -> Iterator[Episode]:
    """Yield ``num`` successful demos from placements seeded by ``(seed, attempt)``, drawn in
    each object's source region (``placement="source"``) or anywhere in its workspace
    (``"workspace"``, see ``Task.sample_poses``). Workspace demos draw from
    ``(seed, attempt, 1)``: numpy pads a shorter seed with zeros (``[s, 0]`` seeds what ``s``
    seeds), so no workspace demo shares its draw with an evaluation configuration (seeded by
    ``EVALUATION_SEED + i``), whatever ``seed``.

    Each episode's frames are released once the consumer asks for the next one. Failed expert
    runs are skipped and reported in ``failures`` as ``(attempt, reason)``. With a calibration
    error in ``conditions``, every episode states the same wrong camera poses and focal lengths
    (drawn from ``(seed, 2)``), as one miscalibrated rig would.
    """
    stated = None
    error = conditions.calibration
    if error is not None:
        rng = np.random.default_rng([seed, 2])
        stated = {}
        for n, c in env.world.cameras.items():
            T = error.stated(c.T_world_cam, rng)
            stated[n] = (error.stated_K(c.K(*env.size), rng), T)
    done, attempt = 0, 0
    max_attempts = max_attempts or 3 * num
    while done < num and attempt < max_attempts:
        poses = env.task.sample_poses(np.random.default_rng(demo_seed(seed, attempt, placement)), placement)
        rec = record_demo(env, poses, f"episode_{done:06d}", seed, attempt, conditions, stated=stated)
        try:
            if rec.success:
                yield rec.episode
                done += 1
            elif failures is not None:
                failures.append((attempt, rec.reason))
        finally:
            rec.store.close()
        attempt += 1
    if done < num:
        raise RuntimeError(f"only {done} of {num} demos succeeded in {max_attempts} attempts")
