"""Compose the edited scene into a control frame: ``C~`` by z-buffer, holes ``Q`` from the
occlusion operators, and the black-filled ``C`` the video model is conditioned on (eqs. 4-7)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import Splatted, splat
from r2rdreamer.projection.occlusion import black_fill, camvis_self_holes, external_occlusion_ring

# per-pixel source labels besides object ids (>= 1); -1 = nothing. ROBOT_UNSEEN marks robot
# samples no source frame saw: their pixels become holes when the config asks for it.
ENVIRONMENT, ROBOT, ROBOT_UNSEEN = 0, -2, -3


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
        unseen_robot: what robot samples no source frame saw look like: ``"material"`` (the
            URDF material colour) or ``"holes"`` (left for the completion model).
        occlusion: apply the occlusion operators (CamVis self-occlusion holes, the external
            ring). False leaves a plain z-buffer render: an ablation, not for real data.
    """

    delta: float = 0.01
    camvis_radius: int = 2
    ext_scale: float = 0.1
    splat_radius: int = 0
    hpr_gamma: float = 2.0
    unseen_robot: str = "material"
    occlusion: bool = True

    def __post_init__(self) -> None:
        if self.unseen_robot not in ("material", "holes"):
            raise ValueError(f"unseen_robot must be 'material' or 'holes', got {self.unseen_robot!r}")
        if self.delta < 0 or self.camvis_radius < 0 or self.ext_scale < 0 or self.splat_radius < 0:
            raise ValueError("delta, camvis_radius, ext_scale and splat_radius must be >= 0")


@dataclass(frozen=True)
class EditedObject:
    """An object's edited points, colours and backside proxy, all in the world frame, and each
    point's footprint ``spacing (N,)`` (m: the size of the source pixel it was lifted from;
    None = one pixel), so a point seen from closer than its source view still covers its area."""

    points: np.ndarray  # (N, 3)
    colors: np.ndarray  # (N, 3) uint8
    proxy: np.ndarray  # (N, 3)
    spacing: np.ndarray | None = None  # (N,)


@dataclass(frozen=True)
class ControlFrame:
    """``rgb`` = C (black where ``holes``), ``unmasked`` = C~, ``holes`` = Q, per-pixel ``depth``
    (m, 0 = nothing, inf = background beyond the depth range) and source ``label`` (object id,
    ENVIRONMENT, ROBOT, ROBOT_UNSEEN, or -1 = nothing)."""

    rgb: np.ndarray
    unmasked: np.ndarray
    holes: np.ndarray
    depth: np.ndarray
    label: np.ndarray

    @property
    def unknown(self) -> np.ndarray:
        """``bool (H, W)``: the pixels a completion model must generate: the holes ``Q`` and
        the pixels no point hit (both black in ``rgb``)."""
        return self.holes | (self.label == -1)


@numba.njit(cache=True, nogil=True)
def _projected_box(p: np.ndarray, fx: float, fy: float, cx: float, cy: float, near: float) -> np.ndarray:
    """``(u_min, v_min, u_max, v_max)`` of the projections of points in front (min > max: none)."""
    box = np.array([np.inf, np.inf, -np.inf, -np.inf])
    for i in range(p.shape[0]):
        z = p[i, 2]
        if z > near:
            u, v = p[i, 0] / z * fx + cx, p[i, 1] / z * fy + cy
            box[0], box[1] = min(box[0], u), min(box[1], v)
            box[2], box[3] = max(box[2], u), max(box[3], v)
    return box


def _object_window(p_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], config: ProjectionConfig):
    """The image window ``(u0, v0, u1, v1)`` an object's operators need (its projection plus
    room for the CamVis patch and the external ring) and the intrinsics of that crop."""
    box = _projected_box(np.ascontiguousarray(p_cam), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                         float(K[1, 2]), 1e-3)
    if box[0] > box[2]:  # nothing in front of the camera
        return None
    lo, hi = np.floor(box[:2]), np.ceil(box[2:])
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


@dataclass(frozen=True)
class RobotPoints:
    """The edited arm's surface samples in the world frame: ``points (N, 3)``, ``colors (N, 3)``
    uint8, ``seen (N,)`` bool (a source frame observed the sample; see ``RobotAppearance``) and
    the samples' mean ``spacing`` (m; each covers the disc it spans in the image, 0 = one pixel)."""

    points: np.ndarray
    colors: np.ndarray
    seen: np.ndarray | None = None
    spacing: float = 0.0

    def labels(self, config: ProjectionConfig) -> np.ndarray:
        labels = np.full(len(self.points), ROBOT, np.int32)
        if config.unseen_robot == "holes" and self.seen is not None:
            labels[~self.seen] = ROBOT_UNSEEN
        return labels


def _inside_silhouettes(scene: Splatted, under: Splatted, points: np.ndarray, spacing: np.ndarray, K: np.ndarray,
                        T_cam_world: np.ndarray, size: tuple[int, int], radius: int) -> Splatted:
    """``scene`` where the objects' footprint discs stay inside the objects' silhouettes: the
    pixels their points hit one each (at ``radius``), closed over the widest spacing of the
    points in the image. Closing fills the gaps between magnified points without growing an
    outline, so a disc that spilled past the silhouette gives its pixel back to ``under`` (the
    layer the objects were rendered over)."""
    z = transform_points(T_cam_world, points)[:, 2]
    front = z > 1e-3
    if not front.any():
        return scene
    pitch = float((spacing[front] * K[0, 0] / z[front]).max())  # the widest point spacing, px
    if pitch <= 1.0 + 1e-6:  # no point magnified: no disc spilled (the usual frame costs no second splat)
        return scene
    k = 2 * int(min(8, np.ceil(pitch / 2))) + 1  # odd (centred); closes gaps up to the pitch, diagonal ones too
    exact = splat(points, K, size, radius=radius, T_cam_points=T_cam_world).hit
    inside = cv2.morphologyEx(exact.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((k, k), np.uint8)).astype(bool)
    spilled = (scene.label >= 1) & ~inside
    if not spilled.any():
        return scene

    def pick(a, b):
        return np.where(spilled if a.ndim == 2 else spilled[..., None], b, a)

    return Splatted(pick(scene.rgb, under.rgb), pick(scene.depth, under.depth), pick(scene.label, under.label),
                    pick(scene.index, np.full_like(scene.index, -1)), pick(scene.score, under.score))


def render_environment(points: np.ndarray, colors: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                       size: tuple[int, int], config: ProjectionConfig = ProjectionConfig()) -> Splatted:
    """The environment layer: world-frame ``points (N, 3)`` and ``colors (N, 3)`` rendered into the
    target camera. Render it once per camera pose for a static environment and pass it to every
    ``project_frame`` call; the result is the same as rendering it with each frame."""
    labels = np.full(len(points), ENVIRONMENT, np.int32)
    return splat(points, K, size, colors, labels, radius=config.splat_radius, T_cam_points=invert(T_world_cam))


def project_frame(objects: dict[int, EditedObject], robot: RobotPoints, environment: Splatted, K: np.ndarray,
                  T_world_cam: np.ndarray, size: tuple[int, int],
                  config: ProjectionConfig = ProjectionConfig()) -> ControlFrame:
    """Render edited objects and the robot over the ``environment`` layer (``render_environment``)
    in the target camera ``K``, ``T_world_cam``, and mask what is unreliable (eqs. 4-7)."""
    T_cam_world = invert(T_world_cam)
    scene = splat(robot.points, K, size, robot.colors, robot.labels(config), radius=config.splat_radius,
                  T_cam_points=T_cam_world, over=environment, spacing=robot.spacing)
    if objects:
        parts = [(o.points, o.colors, np.full(len(o.points), k, np.int32)) for k, o in objects.items()]
        spacing = np.concatenate([o.spacing if o.spacing is not None else np.zeros(len(o.points))
                                  for o in objects.values()])
        points = np.concatenate([p for p, _, _ in parts])
        under = scene
        scene = splat(points, K, size, np.concatenate([c for _, c, _ in parts]),
                      np.concatenate([lab for _, _, lab in parts]), radius=config.splat_radius,
                      T_cam_points=T_cam_world, over=scene, spacing=spacing)
        if spacing.any():
            scene = _inside_silhouettes(scene, under, points, spacing, K, T_cam_world, size, config.splat_radius)
    holes = scene.label == ROBOT_UNSEEN
    for k, obj in objects.items() if config.occlusion else ():
        if not len(obj.points):
            continue
        p_cam = transform_points(T_cam_world, obj.points)
        window = _object_window(p_cam, K, size, config)
        if window is None:
            continue
        (u0, v0, u1, v1), K_crop = window
        crop = (u1 - u0, v1 - v0)
        shown = scene.label[v0:v1, u0:u1] == k
        local = camvis_self_holes(p_cam, transform_points(T_cam_world, obj.proxy), K_crop, crop,
                                  config.camvis_radius, config.hpr_gamma, config.splat_radius) & shown
        local |= external_occlusion_ring(shown, config.ext_scale)
        holes[v0:v1, u0:u1] |= local
    return ControlFrame(black_fill(scene.rgb, holes), scene.rgb, holes, scene.depth, scene.label)
