"""Scripted experts: grasp/place waypoints turned into a dense absolute EE-pose command stream."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


@dataclass(frozen=True)
class Waypoint:
    """Reach ``T_world_ee`` in ``duration`` seconds with the gripper commanded to ``gripper``."""

    T_world_ee: np.ndarray  # (4, 4)
    gripper: float
    duration: float


def top_down(position: np.ndarray, yaw: float) -> np.ndarray:
    """``T_world_ee`` with the gripper pointing down (tcp z = world -z), fingers closing along
    the direction at angle ``yaw + pi/2`` in the table plane."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix() @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = position
    return T


def wrap_yaw(yaw: float, period: float = np.pi) -> float:
    """Equivalent gripper yaw in ``[-period/2, period/2)`` (a parallel gripper is pi-symmetric)."""
    return float((yaw + period / 2) % period - period / 2)


def densify(T_start: np.ndarray, g_start: float, waypoints: list[Waypoint], fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Commands ``(N, 4, 4)`` and gripper ``(N,)`` at ``fps``: min-jerk position, slerp rotation."""
    poses, grips = [], []
    T_prev = T_start
    for wp in waypoints:
        n = max(1, int(round(wp.duration * fps)))
        s = np.arange(1, n + 1) / n
        s = 10 * s**3 - 15 * s**4 + 6 * s**5  # min-jerk time scaling
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_prev[:3, :3], wp.T_world_ee[:3, :3]])))
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = slerp(s).as_matrix()
        T[:, :3, 3] = T_prev[:3, 3] + s[:, None] * (wp.T_world_ee[:3, 3] - T_prev[:3, 3])
        poses.append(T)
        grips.append(np.full(n, wp.gripper))
        T_prev = wp.T_world_ee
    del g_start
    return np.concatenate(poses), np.concatenate(grips)


def pick_and_place(T_grasp: np.ndarray, T_place: np.ndarray, lift: float = 0.12, approach: float = 0.08,
                   speed: float = 0.25) -> list[Waypoint]:
    """Waypoints of one pick-and-place skill between two top-down EE poses (world frame)."""

    def travel(a: np.ndarray, b: np.ndarray) -> float:
        return max(0.6, float(np.linalg.norm(b[:3, 3] - a[:3, 3])) / speed)

    pre, post = above(T_grasp, approach), above(T_grasp, lift)
    pre_place, place_up = above(T_place, lift), above(T_place, approach)
    return [
        Waypoint(pre, 0.0, 1.5),
        Waypoint(T_grasp, 0.0, 1.0),
        Waypoint(T_grasp, 1.0, 0.6),  # close
        Waypoint(post, 1.0, 1.0),
        Waypoint(pre_place, 1.0, travel(post, pre_place)),
        Waypoint(T_place, 1.0, 1.0),
        Waypoint(T_place, 0.0, 0.5),  # open
        Waypoint(place_up, 0.0, 0.8),
    ]


def carry(T_world_ee_grasp: np.ndarray, T_world_obj_grasp: np.ndarray, T_world_obj: np.ndarray) -> np.ndarray:
    """EE pose that puts a rigidly held object at ``T_world_obj``, given the poses at grasp time."""
    return T_world_obj @ np.linalg.inv(T_world_obj_grasp) @ T_world_ee_grasp


def above(T: np.ndarray, dz: float) -> np.ndarray:
    """``T`` moved up by ``dz`` metres (world z)."""
    out = T.copy()
    out[2, 3] += dz
    return out
