"""Refine a camera's extrinsics from the robot: the arm, posed by its recorded joints, is a known
calibration object in every frame.

Per iteration, over frames spread through the episodes: render the arm model's silhouette at
the current ``T_world_cam`` estimate, widened by a margin, and lift the measured depth of the
pixels inside it (object pixels excluded) to the world; pair each point with the nearest
sample of the posed arm surface; keep pairs closer than a trimming distance that shrinks from
``TRIM_START_M`` to ``TRIM_END_M``; solve the point-to-plane least squares (Huber-weighted) for
a small world-frame correction ``exp(xi)``, and apply it on the left:
``T_world_cam <- exp(xi) @ T_world_cam``. With ``focal=True`` a seventh unknown, the
relative change ``delta`` of the focal length (``fx`` and ``fy`` together, principal point
kept), joins the same least squares: a depth pixel lifted with focal ``f (1 + delta)`` moves by
``-delta (x, y, 0)`` in the camera frame, and measured depth keeps it apart from a move along
the optical axis. The residual is the median point-to-plane distance of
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
    correction; ``K_before`` / ``K_after`` (3, 3): the intrinsics (equal unless the focal
    length was refined); ``frames`` and ``points`` used at the last iteration."""

    camera: str
    T_world_cam_before: np.ndarray
    T_world_cam_after: np.ndarray
    K_before: np.ndarray
    K_after: np.ndarray
    residual_before_m: float
    residual_after_m: float
    translation_m: float
    rotation_deg: float
    frames: int
    points: int

    @property
    def focal_change(self) -> float:
        """The relative change of the focal length (``fx_after / fx_before - 1``)."""
        return float(self.K_after[0, 0] / self.K_before[0, 0] - 1.0)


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
    """Measured arm points (world, at ``T`` and ``K``), their nearest model samples and normals,
    the direction each point moves per unit focal change (world), and the frames used."""
    p_all, m_all, n_all, g_all, used = [], [], [], [], 0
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
        local, _ = depth_to_points(f.depth, K, mask=region)
        points = transform_points(T, local)
        dist, idx = f.tree.query(points, distance_upper_bound=trim)
        keep = np.isfinite(dist)
        if keep.sum() < 10:
            continue
        used += 1
        p_all.append(points[keep])
        m_all.append(f.surface[idx[keep]])
        n_all.append(f.normals[idx[keep]])
        g_all.append(-local[keep, :2] @ T[:3, :2].T)  # d p / d delta = -R (x, y, 0)
    if not p_all:
        empty = np.zeros((0, 3))
        return empty, empty, empty, empty, 0
    return np.concatenate(p_all), np.concatenate(m_all), np.concatenate(n_all), np.concatenate(g_all), used


def _step(p: np.ndarray, m: np.ndarray, n: np.ndarray, g: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """The world-frame correction ``(4, 4)`` minimising Huber point-to-plane residuals, and the
    relative focal change (0 unless ``g``, each point's ``d p / d delta``, is given)."""
    r = np.einsum("ij,ij->i", n, p - m)
    columns = [np.cross(p, n), n]  # d r / d (omega, t)
    if g is not None:
        columns.append(np.einsum("ij,ij->i", n, g)[:, None])  # d r / d delta
    A = np.concatenate(columns, axis=1)
    w = np.minimum(1.0, HUBER_M / np.maximum(np.abs(r), 1e-12))
    H = (A * w[:, None]).T @ A + 1e-9 * np.eye(A.shape[1])
    xi = -np.linalg.solve(H, (A * w[:, None]).T @ r)
    D = np.eye(4)
    D[:3, :3] = Rotation.from_rotvec(xi[:3]).as_matrix()
    D[:3, 3] = xi[3:6]
    return D, float(xi[6]) if g is not None else 0.0


def _residual(frames: list[_Frame], K: np.ndarray, T: np.ndarray, margin_px: int) -> tuple[float, int]:
    p, m, n, _, _ = _pairs(frames, K, T, RESIDUAL_GATE_M, margin_px)
    if len(p) == 0:
        return float("nan"), 0
    return float(np.median(np.abs(np.einsum("ij,ij->i", n, p - m)))), len(p)


def refine_extrinsics(episodes: Sequence[Episode], robot, camera: str, frames: int = 24, iterations: int = 30,
                      where: str = "calibrate", focal: bool = False) -> Calibration:
    """Refine ``camera``'s static ``T_world_cam`` (see the module docstring) from ``frames``
    frames spread over ``episodes``, and its focal length too when ``focal``; ``robot``: the
    arm's ``RobotModel``. Refused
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
    T, K0 = T0.copy(), K.copy()
    for k in range(iterations):
        trim = TRIM_START_M * (TRIM_END_M / TRIM_START_M) ** (k / max(1, iterations - 1))
        margin = int(np.ceil(trim * K[0, 0] / max(depth, 1e-3))) + 1  # the trim distance in pixels
        p, m, n, g, used = _pairs(data, K, T, trim, min(margin, width // 4))
        if len(p) < MIN_POINTS:
            raise InputError(f"the arm is not in view enough to calibrate from ({len(p)} arm points in {len(data)} "
                             f"frames; need {MIN_POINTS})", f"{where}: cameras.{camera}")
        D, delta = _step(p, m, n, g if focal else None)
        T = D @ T
        if delta:
            K = K.copy()
            K[[0, 1], [0, 1]] *= 1.0 + delta
    before, _ = _residual(data, K0, T0, 2)
    after, points = _residual(data, K, T, 2)
    dt, dr = pose_difference(T0, T)
    return Calibration(camera, T0, T, K0, K, before, after, dt, dr, used, points)


def arm_residual(episode: Episode, robot, camera: str, frames: int = 6) -> float | None:
    """The median arm depth residual (metres) at the stated calibration over ``frames`` frames:
    above ``WARN_RESIDUAL_M`` the calibration is likely off. None when it cannot be measured
    (no depth, no static calibration, the arm out of view)."""
    cam = episode.cameras.get(camera)
    if cam is None or cam.depth is None or not cam.has_calibration or not cam.is_static:
        return None
    value, points = _residual(_frames([episode], camera, robot, frames), cam.K, cam.T_world_cam[0], 2)
    return value if points >= MIN_POINTS else None
