"""Compose the edited scene into a control frame: ``C~`` by z-buffer, holes ``Q`` from the
occlusion operators, and the black-filled ``C`` the video model is conditioned on (eqs. 4-7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2rdreamer.geometry.camera import project, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import splat
from r2rdreamer.projection.occlusion import black_fill, camvis, external_occlusion_ring, self_occlusion_holes

ENVIRONMENT, ROBOT = 0, -2  # per-pixel source labels besides object ids (>= 1); -1 = nothing


@dataclass(frozen=True)
class ProjectionConfig:
    """Occlusion-aware projection parameters.

    Attributes:
        delta: backside proxy offset behind the source-visible surface (m).
        camvis_radius: local z-buffer patch radius r of CamVis (px, Chebyshev).
        ext_scale: width of the external-occlusion ring as a fraction of the object's image size.
        splat_radius: disc radius each point covers when rendering (px). 0 is exact when the
            target camera samples the scene no more densely than the source did; raise it for
            voxel-downsampled clouds or closer viewpoints (foreground discs then also grow
            over the background by that many pixels).
        hpr_gamma: HPR spherical-flip exponent (R = max|p| * 10**gamma).
    """

    delta: float = 0.01
    camvis_radius: int = 2
    ext_scale: float = 0.1
    splat_radius: int = 0
    hpr_gamma: float = 2.0


@dataclass(frozen=True)
class EditedObject:
    """An object's edited points, colours and backside proxy, all in the world frame."""

    points: np.ndarray  # (N, 3)
    colors: np.ndarray  # (N, 3) uint8
    proxy: np.ndarray  # (N, 3)


@dataclass(frozen=True)
class ControlFrame:
    """``rgb`` = C (black where ``holes``), ``unmasked`` = C~, ``holes`` = Q, per-pixel ``depth``
    (m, 0 = nothing) and source ``label`` (object id, ENVIRONMENT, ROBOT, or -1)."""

    rgb: np.ndarray
    unmasked: np.ndarray
    holes: np.ndarray
    depth: np.ndarray
    label: np.ndarray


def _object_window(p_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], config: ProjectionConfig):
    """The image window ``(u0, v0, u1, v1)`` an object's operators need (its projection plus
    room for the CamVis patch and the external ring) and the intrinsics of that crop."""
    front = p_cam[:, 2] > 1e-3
    if not front.any():
        return None
    uv = project(K, p_cam[front])
    lo, hi = np.floor(uv.min(axis=0)), np.ceil(uv.max(axis=0))
    extent = float(np.sqrt(max(1.0, (hi - lo).prod())))
    margin = int(np.ceil(config.ext_scale * extent)) + config.camvis_radius + config.splat_radius + 4
    w, h = size
    u0, v0 = int(max(0, lo[0] - margin)), int(max(0, lo[1] - margin))
    u1, v1 = int(min(w, hi[0] + margin + 1)), int(min(h, hi[1] + margin + 1))
    if u1 <= u0 or v1 <= v0:
        return None
    K_crop = K.copy()
    K_crop[0, 2] -= u0
    K_crop[1, 2] -= v0
    return (u0, v0, u1, v1), K_crop


def project_frame(objects: dict[int, EditedObject], robot_points: np.ndarray, robot_colors: np.ndarray,
                  env_points: np.ndarray, env_colors: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                  size: tuple[int, int], config: ProjectionConfig = ProjectionConfig()) -> ControlFrame:
    """Render objects + robot + environment into the target camera and mask what is unreliable."""
    T_cam_world = invert(T_world_cam)
    parts = [(env_points, env_colors, ENVIRONMENT), (robot_points, robot_colors, ROBOT)]
    parts += [(o.points, o.colors, k) for k, o in objects.items()]
    points = np.concatenate([transform_points(T_cam_world, p) for p, _, _ in parts])
    colors = np.concatenate([c for _, c, _ in parts])
    labels = np.concatenate([np.full(len(p), k, np.int32) for p, _, k in parts])
    scene = splat(points, K, size, colors, labels, radius=config.splat_radius)
    holes = np.zeros(scene.hit.shape, bool)
    for k, obj in objects.items():
        if not len(obj.points):
            continue
        p_cam = transform_points(T_cam_world, obj.points)
        b_cam = transform_points(T_cam_world, obj.proxy)
        window = _object_window(p_cam, K, size, config)
        if window is None:
            continue
        (u0, v0, u1, v1), K_crop = window
        crop = (u1 - u0, v1 - v0)
        shown = scene.label[v0:v1, u0:u1] == k
        trusted = camvis(p_cam, b_cam, K_crop, crop, config.camvis_radius, config.hpr_gamma)
        local = self_occlusion_holes(p_cam, trusted, K_crop, crop, config.splat_radius) & shown
        local |= external_occlusion_ring(shown, config.ext_scale)
        holes[v0:v1, u0:u1] |= local
    return ControlFrame(black_fill(scene.rgb, holes), scene.rgb, holes, scene.depth, scene.label)
