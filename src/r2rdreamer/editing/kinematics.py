"""Joint trajectories of edited demos: IK along the edited end-effector path on one branch, the
per-frame joint step bound, where a path steps too far (and how much slower it must go), and
the choice between a parallel gripper's two equivalent grasp orientations.

Poses are ``T_world_ee (4, 4)`` in the robot base (= world) frame; joints in radians.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from r2rdreamer.editing.config import FALLBACK_JOINT_STEP, MotionConfig
from r2rdreamer.editing.diagnose import Rejection, SegmentLabels
from r2rdreamer.editing.trajectory import Trajectory
from r2rdreamer.robot.model import IKResult, RobotModel

BRIDGE_STEPS = 4  # sub-poses tried between two frames before IK restarts from random configurations
RETIME_MARGIN = 1.1  # a motion slowed down for a joint step is slowed this much more than the excess
MAX_STRETCH = 3.0  # a step needing more than this is a change of IK branch, not speed: not retimed


def joint_step_bound(robot: RobotModel, fps: float, step: float | None) -> np.ndarray:
    """``(J,)`` largest change per frame of each joint (rad): ``step``, or the URDF velocity
    limit over ``fps`` (``FALLBACK_JOINT_STEP`` where the URDF has none)."""
    if step is not None:
        return np.full(len(robot.joint_names), float(step))
    v = np.asarray(robot.model.velocityLimit[robot.v_index], dtype=np.float64)
    return np.where(np.isfinite(v) & (v > 0), v / fps, FALLBACK_JOINT_STEP)


def half_turn(axis: np.ndarray) -> np.ndarray:
    """``(4, 4)`` turn by pi about ``axis (3,)`` (a frame's own axis), no translation."""
    F = np.eye(4)
    F[:3, :3] = Rotation.from_rotvec(np.pi * np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)).as_matrix()
    return F


def _between(A: np.ndarray, B: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses ``(len(s), 4, 4)`` from ``A`` to ``B`` at fractions ``s`` (lerp, slerp)."""
    T = np.tile(np.eye(4), (len(s), 1, 1))
    T[:, :3, 3] = A[:3, 3] + s[:, None] * (B[:3, 3] - A[:3, 3])
    T[:, :3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([A[:3, :3], B[:3, :3]])))(s).as_matrix()
    return T


class TrajectoryIK:
    """IK of edited trajectories for ``robot`` at ``fps`` under ``config`` (see the module)."""

    def __init__(self, robot: RobotModel, fps: float, config: MotionConfig, labels: SegmentLabels) -> None:
        self.robot, self.config, self.labels = robot, config, labels
        self.max_step = joint_step_bound(robot, fps, config.max_joint_step)

    def _row_keys(self, traj: Trajectory) -> np.ndarray:
        keys = np.empty(len(traj), dtype=np.int64)
        for row in traj.segments:
            keys[row.start:row.end] = row.key
        return keys

    def _step(self, T_prev: np.ndarray, T: np.ndarray, q_prev: np.ndarray, rng: np.random.Generator) -> IKResult:
        """Joints at ``T`` from ``q_prev`` (at ``T_prev``): warm start, then a continuation
        through sub-poses (stays on the branch), then random restarts."""
        r = self.robot.ik(T, q_prev, restarts=0)
        if r.success:
            return r
        q = q_prev
        for P in _between(T_prev, T, np.arange(1, BRIDGE_STEPS + 1) / BRIDGE_STEPS):
            r = self.robot.ik(P, q, restarts=0)
            if not r.success:
                break
            q = r.q
        if r.success:
            return r
        return self.robot.ik(T, q_prev, rng, restarts=self.config.ik_restarts)

    def solve(self, traj: Trajectory, q_start: np.ndarray, rng: np.random.Generator) -> np.ndarray | Rejection:
        """``(T', J)`` joints reaching every observed pose of ``traj`` from ``q_start``, or an
        ``unreachable`` rejection naming the segment and the joint held at its limit."""
        q = np.empty((len(traj), len(q_start)))
        q[0] = q_start
        for i in range(1, len(traj)):
            r = self._step(traj.states[i - 1], traj.states[i], q[i - 1], rng)
            if not r.success:
                return Rejection("unreachable", self._unreachable(r, self.labels.of(int(self._row_keys(traj)[i]))))
            q[i] = r.q
        return q

    def _unreachable(self, r: IKResult, label: str) -> str:
        rb = self.robot
        span = rb.q_high - rb.q_low
        at_low, at_high = r.q - rb.q_low < 1e-3 * span, rb.q_high - r.q < 1e-3 * span
        for j in range(len(r.q)):
            if at_low[j] or at_high[j]:
                return f"{label}: {rb.joint_names[j]} at its {'lower' if at_low[j] else 'upper'} limit"
        return f"{label}: out of reach"

    def jumps(self, traj: Trajectory, q: np.ndarray) -> tuple[dict[int, float], Rejection] | None:
        """None when no joint steps more than ``max_step`` between frames; else the regenerated
        motions to slow down (position in the parse -> factor on their frame count; empty when
        a step lies in a skill, whose source timing is kept, or is more than ``MAX_STRETCH``
        times the bound) and the rejection to use when that is not done."""
        if len(q) < 2:
            return None
        ratio = np.abs(np.diff(q, axis=0)) / self.max_step  # (T'-1, J)
        over = ratio.max(axis=1) > 1.0
        if not over.any():
            return None
        keys = self._row_keys(traj)
        regenerated = {row.key for row in traj.segments if row.lift is not None}
        slower: dict[int, float] = {}
        fixable = True
        for i in np.flatnonzero(over):
            motions = {int(keys[i]), int(keys[i + 1])} & regenerated
            if not motions or ratio[i].max() * RETIME_MARGIN > MAX_STRETCH:
                fixable = False
            for k in motions:
                slower[k] = max(slower.get(k, 1.0), float(ratio[i].max()) * RETIME_MARGIN)
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        rejection = Rejection("joint_jump", f"{self.robot.joint_names[j]} in {self.labels.of(int(keys[i + 1]))}")
        return (slower if fixable else {}), rejection

    def closer_turn(self, targets: list[np.ndarray], q_source: np.ndarray, flip: np.ndarray) -> np.ndarray:
        """Identity or ``flip``: whichever lets IK reach every pose ``targets[i] @ F`` from
        ``q_source[i] (J,)`` with the smaller largest joint change over them (identity on a tie,
        and when the turned poses are not all reached)."""
        def cost(F: np.ndarray) -> float:
            worst = 0.0
            for T, q in zip(targets, q_source):
                r = self.robot.ik(T @ F, q, restarts=0)
                if not r.success:
                    return np.inf
                worst = max(worst, float(np.abs(r.q - q).max()))
            return worst

        return flip if cost(flip) < cost(np.eye(4)) else np.eye(4)
