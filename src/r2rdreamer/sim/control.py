"""Absolute end-effector pose + gripper commands -> joint position targets, at the control rate.

IK is damped least squares on MuJoCo's body Jacobian of the tool centre point, warm-started
from the current joints and clipped to the joint limits. Within one control period the arm's
joint targets are interpolated linearly, so a 10 Hz command stream drives a smooth motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.robot.descriptions import PANDA_FINGER_OPEN_M
from r2rdreamer.sim.world import World


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray  # (7,)
    pos_err: float  # metres
    rot_err: float  # radians
    converged: bool


class Controller:
    """Drives a ``World``'s Panda from EE pose targets (world frame) and gripper commands."""

    def __init__(self, world: World, fps: float, pos_tol: float = 1e-3, rot_tol: float = 1e-2) -> None:
        self.world = world
        self.scratch = mujoco.MjData(world.model)
        self.substeps = int(round(1.0 / (fps * world.model.opt.timestep)))
        self.pos_tol, self.rot_tol = pos_tol, rot_tol
        model = world.model
        joints = [int(np.flatnonzero(model.jnt_qposadr == a)[0]) for a in world.arm_qpos]
        self.q_low = model.jnt_range[joints, 0]
        self.q_high = model.jnt_range[joints, 1]

    def ik(self, T_world_ee: np.ndarray, q_init: np.ndarray, iters: int = 200, damping: float = 1e-3) -> IKResult:
        """Joint positions that put the tool centre point at ``T_world_ee (4, 4)``."""
        w, d = self.world, self.scratch
        d.qpos[:] = w.data.qpos
        q = np.clip(np.asarray(q_init, dtype=np.float64).copy(), self.q_low, self.q_high)
        jacp, jacr = np.zeros((3, w.model.nv)), np.zeros((3, w.model.nv))
        R_target = T_world_ee[:3, :3]
        for _ in range(iters):
            d.qpos[w.arm_qpos] = q
            mujoco.mj_kinematics(w.model, d)
            mujoco.mj_comPos(w.model, d)
            pos_err = T_world_ee[:3, 3] - d.xpos[w.ee_body]
            R = d.xmat[w.ee_body].reshape(3, 3)
            rot_err = Rotation.from_matrix(R_target @ R.T).as_rotvec()
            pe, re = float(np.linalg.norm(pos_err)), float(np.linalg.norm(rot_err))
            if pe < self.pos_tol * 0.1 and re < self.rot_tol * 0.1:
                break
            mujoco.mj_jacBody(w.model, d, jacp, jacr, w.ee_body)
            J = np.vstack([jacp[:, w.arm_dof], jacr[:, w.arm_dof]])
            err = np.concatenate([pos_err, rot_err])
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
            scale = min(1.0, 0.2 / max(np.abs(dq).max(), 1e-12))  # at most 0.2 rad per iteration
            q = np.clip(q + scale * dq, self.q_low, self.q_high)
        return IKResult(q, pe, re, pe < self.pos_tol and re < self.rot_tol)

    def step(self, T_world_ee: np.ndarray, gripper: float, after_substep=None) -> IKResult:
        """Apply one command (EE pose target, gripper in [0, 1]) and simulate one control period.

        ``after_substep(data)`` runs after every physics step (e.g. to carry pinched cloth)."""
        w = self.world
        q_now = w.data.ctrl[w.arm_act].copy()
        result = self.ik(T_world_ee, q_now)
        finger = PANDA_FINGER_OPEN_M * (1.0 - float(np.clip(gripper, 0.0, 1.0)))
        w.data.ctrl[w.finger_act] = finger
        for k in range(1, self.substeps + 1):
            w.data.ctrl[w.arm_act] = q_now + (result.q - q_now) * (k / self.substeps)
            mujoco.mj_step(w.model, w.data)
            if after_substep is not None:
                after_substep(w.data)
        return result
