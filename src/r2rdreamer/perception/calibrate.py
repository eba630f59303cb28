"""Refine a camera's extrinsics from the robot: the arm, posed by its recorded joints, is a known
calibration object in every frame.

Per iteration, over frames spread through the episodes: render the arm model's silhouette at
the current ``T_world_cam`` estimate, widened by a margin, and lift the measured depth of the
pixels inside it (object pixels excluded) to the world; pair each point with the nearest
sample of the posed arm surface; keep pairs closer than a trimming distance that shrinks from
``TRIM_START_M`` to ``TRIM_END_M``; solve the point-to-plane least squares (Huber-weighted) for
a small world-frame correction ``exp(xi)``, and apply it on the left:
``T_world_cam <- exp(xi) @ T_world_cam``. The residual is the median point-to-plane distance of
the pairs within ``RESIDUAL_GATE_M``, at the stated and at the refined calibration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import depth_to_points, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import splat

TRIM_START_M, TRIM_END_M = 0.10, 0.008  # pair distance kept, first and last iteration
RESIDUAL_GATE_M = 0.02  # pairs counted in the reported residual
HUBER_M = 0.005
MIN_POINTS = 400  # arm points over all frames below which the extrinsics are not constrained
WARN_RESIDUAL_M = 0.003  # off: true pose + noisy depth leaves 1.5 mm, 2 cm / 2 deg off gives 5.5+ mm


@dataclass(frozen=True)
class Calibration:
    """The refined extrinsics of one camera. ``T_world_cam_before`` / ``after`` (4, 4);
    ``residual_before_m`` / ``after_m``: median point-to-plane distance (metres) between the
    measured arm and its model; ``translation_m`` / ``rotation_deg``: the size of the
    correction; ``frames`` and ``points`` used at the last iteration."""

    camera: str
    T_world_cam_before: np.ndarray
    T_world_cam_after: np.ndarray
    residual_before_m: float
    residual_after_m: float
    translation_m: float
    rotation_deg: float
    frames: int
    points: int


@dataclass(frozen=True)
class _Frame:
    depth: np.ndarray
    labels: np.ndarray | None
    surface: np.ndarray  # (N, 3) posed arm samples, world
    normals: np.ndarray  # (N, 3)
    tree: cKDTree


def pose_difference(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Translation (metres) and rotation (degrees) between two ``(4, 4)`` poses."""
    D = invert(T_a) @ T_b
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(np.rad2deg(Rotation.from_matrix(D[:3, :3]).magnitude()))


def _frames(episodes: Sequence[Episode], camera: str, robot, count: int) -> list[_Frame]:
    picks = [(e, t) for e in episodes for t in range(e.num_frames)]
    index = np.linspace(0, len(picks) - 1, min(count, len(picks))).round().astype(int)
    out = []
    for i in index:
        ep, t = picks[i]
        cam = ep.cameras[camera]
        g = float(ep.robot.gripper[t]) if ep.robot.gripper is not None else 0.0
        surface = robot.surface_points(ep.robot.joint_positions[t], g)
        labels = cam.mask(t) if cam.masks is not None else None
        out.append(_Frame(np.asarray(cam.depth[t], np.float32), labels, surface.points, surface.normals,
                          cKDTree(surface.points)))
    return out


def _pairs(frames: list[_Frame], K: np.ndarray, T: np.ndarray, trim: float, margin_px: int):
    """Measured arm points (world, at ``T``) and their nearest model samples and normals."""
    p_all, m_all, n_all, used = [], [], [], 0
    kernel = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
    T_cam_world = invert(T)
    for f in frames:
        h, w = f.depth.shape
        silhouette = splat(transform_points(T_cam_world, f.surface), K, (w, h), radius=1).hit
        region = cv2.dilate(silhouette.astype(np.uint8), kernel) > 0
        region &= f.depth > 0
        if f.labels is not None:
            region &= f.labels == 0
        if not region.any():
            continue
        points, _ = depth_to_points(f.depth, K, T, mask=region)
        dist, idx = f.tree.query(points, distance_upper_bound=trim)
        keep = np.isfinite(dist)
        if keep.sum() < 10:
            continue
        used += 1
        p_all.append(points[keep])
        m_all.append(f.surface[idx[keep]])
        n_all.append(f.normals[idx[keep]])
    if not p_all:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), 0
    return np.concatenate(p_all), np.concatenate(m_all), np.concatenate(n_all), used


def _step(p: np.ndarray, m: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The world-frame correction ``(4, 4)`` minimising Huber point-to-plane residuals."""
    r = np.einsum("ij,ij->i", n, p - m)
    A = np.concatenate([np.cross(p, n), n], axis=1)  # d r / d (omega, t)
    w = np.minimum(1.0, HUBER_M / np.maximum(np.abs(r), 1e-12))
    H = (A * w[:, None]).T @ A + 1e-9 * np.eye(6)
    xi = -np.linalg.solve(H, (A * w[:, None]).T @ r)
    D = np.eye(4)
    D[:3, :3] = Rotation.from_rotvec(xi[:3]).as_matrix()
    D[:3, 3] = xi[3:]
    return D


def _residual(frames: list[_Frame], K: np.ndarray, T: np.ndarray, margin_px: int) -> tuple[float, int]:
    p, m, n, _ = _pairs(frames, K, T, RESIDUAL_GATE_M, margin_px)
    if len(p) == 0:
        return float("nan"), 0
    return float(np.median(np.abs(np.einsum("ij,ij->i", n, p - m)))), len(p)


def refine_extrinsics(episodes: Sequence[Episode], robot, camera: str, frames: int = 24, iterations: int = 30,
                      where: str = "calibrate") -> Calibration:
    """Refine ``camera``'s static ``T_world_cam`` (see the module docstring) from ``frames``
    frames spread over ``episodes``; ``robot``: the arm's ``RobotModel``. Refused
    (``InputError`` naming ``where``) without depth, without a calibration to start from, or
    when too few arm pixels are in view to constrain the pose."""
    first = episodes[0].cameras.get(camera)
    if first is None:
        raise InputError(f"no camera {camera!r} (have {sorted(episodes[0].cameras)})", where)
    if first.depth is None:
        raise InputError("has no depth: calibration aligns the arm's model with measured depth", f"{where}: "
                         f"cameras.{camera}")
    if not first.has_calibration or not first.is_static:
        raise InputError("needs a static camera with a stated K and T_world_cam to start from",
                         f"{where}: cameras.{camera}")
    K, T0 = first.K, first.T_world_cam[0]
    data = _frames(episodes, camera, robot, frames)
    width = first.image_size[0]
    depth = float(np.median([np.median(f.depth[f.depth > 0]) for f in data if (f.depth > 0).any()]))
    T = T0.copy()
    for k in range(iterations):
        trim = TRIM_START_M * (TRIM_END_M / TRIM_START_M) ** (k / max(1, iterations - 1))
        margin = int(np.ceil(trim * K[0, 0] / max(depth, 1e-3))) + 1  # the trim distance in pixels
        p, m, n, used = _pairs(data, K, T, trim, min(margin, width // 4))
        if len(p) < MIN_POINTS:
            raise InputError(f"the arm is not in view enough to calibrate from ({len(p)} arm points in {len(data)} "
                             f"frames; need {MIN_POINTS})", f"{where}: cameras.{camera}")
        T = _step(p, m, n) @ T
    before, _ = _residual(data, K, T0, 2)
    after, points = _residual(data, K, T, 2)
    dt, dr = pose_difference(T0, T)
    return Calibration(camera, T0, T, before, after, dt, dr, used, points)


def arm_residual(episode: Episode, robot, camera: str, frames: int = 6) -> float | None:
    """The median arm depth residual (metres) at the stated calibration over ``frames`` frames:
    above ``WARN_RESIDUAL_M`` the calibration is likely off. None when it cannot be measured
    (no depth, no static calibration, the arm out of view)."""
    cam = episode.cameras.get(camera)
    if cam is None or cam.depth is None or not cam.has_calibration or not cam.is_static:
        return None
    value, points = _residual(_frames([episode], camera, robot, frames), cam.K, cam.T_world_cam[0], 2)
    return value if points >= MIN_POINTS else None
