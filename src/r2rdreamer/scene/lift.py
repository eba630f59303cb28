"""Lift one source frame into world-frame point sets: task objects (from label masks + depth),
the environment (every other valid depth pixel, robot pixels excluded) and the robot mask
(from the robot model alone, no segmentation model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from r2rdreamer.geometry.camera import depth_to_points, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import splat

ROBOT_DEPTH_TOL_M = 0.03  # a pixel is the robot's when its depth is within this of the model's


@dataclass(frozen=True)
class PointSet:
    """Points ``(N, 3)`` in the world frame, their colours ``(N, 3)`` uint8 and source pixels ``(N,)``
    (flat index ``v * W + u`` in the frame they were lifted from)."""

    points: np.ndarray
    colors: np.ndarray
    pixels: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class LiftedFrame:
    objects: dict[int, PointSet]  # label id -> points of that object
    environment: PointSet
    robot_mask: np.ndarray  # (H, W) bool
    robot: PointSet  # the robot-mask pixels with valid depth, as the camera saw them


def robot_mask(robot_points_world: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
               tol: float = ROBOT_DEPTH_TOL_M, radius: int = 1) -> np.ndarray:
    """``bool (H, W)``: pixels where the posed robot model is the visible surface (its splatted
    depth agrees with the measured depth) or where depth is missing inside its silhouette."""
    h, w = depth.shape
    model = splat(transform_points(invert(T_world_cam), robot_points_world), K, (w, h), radius=radius)
    near_model = np.abs(depth - model.depth) < tol
    return model.hit & (near_model | (depth <= 0))


def lift_frame(rgb: np.ndarray, depth: np.ndarray, labels: np.ndarray | None, K: np.ndarray,
               T_world_cam: np.ndarray, robot: np.ndarray | None = None) -> LiftedFrame:
    """Split a frame into object, environment and robot parts.

    Args:
        rgb: ``uint8 (H, W, 3)``; depth: ``float32 (H, W)`` metres; labels: ``(H, W)`` object ids
            (0 = none) or None; robot: ``bool (H, W)`` robot pixels (see ``robot_mask``) or None.
    """
    h, w = depth.shape
    robot = np.zeros((h, w), bool) if robot is None else robot
    labels = np.zeros((h, w), np.int32) if labels is None else labels
    objects = lift_objects(rgb, depth, labels, K, T_world_cam, robot)
    return LiftedFrame(objects, _lift(rgb, depth, K, T_world_cam, (labels == 0) & ~robot), robot,
                       _lift(rgb, depth, K, T_world_cam, robot))


def _lift(rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, mask: np.ndarray) -> PointSet:
    points, pixels = depth_to_points(depth, K, T_world_cam, mask)
    return PointSet(points, rgb.reshape(-1, 3)[pixels], pixels)


def lift_objects(rgb: np.ndarray, depth: np.ndarray, labels: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                 robot: np.ndarray) -> dict[int, PointSet]:
    """Object id -> its lifted pixels (world frame), robot pixels ``robot (H, W)`` excluded;
    ``labels (H, W)`` object ids, 0 = none. Only the pixels inside the objects' bounding box
    are unprojected."""
    objects: dict[int, PointSet] = {}
    rows, cols = np.flatnonzero(labels.any(axis=1)), np.flatnonzero(labels.any(axis=0))
    if not len(rows):
        return objects
    v0, v1, u0, u1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    window, w = labels[v0:v1, u0:u1], depth.shape[1]
    K_crop = np.asarray(K, dtype=np.float64).copy()
    K_crop[0, 2] -= u0
    K_crop[1, 2] -= v0
    free = ~robot[v0:v1, u0:u1]
    depth_crop, rgb_flat = depth[v0:v1, u0:u1], rgb.reshape(-1, 3)
    for k in np.unique(window):
        if k == 0:
            continue
        points, local = depth_to_points(depth_crop, K_crop, T_world_cam, (window == k) & free)
        pixels = (local // (u1 - u0) + v0) * w + local % (u1 - u0) + u0
        objects[int(k)] = PointSet(points, rgb_flat[pixels], pixels)
    return objects


class FusedEnvironment:
    """The static background of a static camera, fused over frames, so pixels the arm or an
    object covers now are filled from frames where the background was seen. Shrinks the holes
    the video model has to invent.

    A pixel takes a frame's observation when it shows the environment (not an object, not
    within ``margin`` pixels of the robot mask, which may miss the arm's silhouette) and is not
    nearer than what the pixel already holds by more than ``tol`` metres: the background is
    the farthest static surface, so anything passing in front of it is ignored.

    Background pixels with no depth in any frame (beyond the sensor's range, e.g. a far wall)
    cannot be lifted; their latest colour is kept as ``far_rgb`` where ``far`` is set, for
    a target camera that is the source camera."""

    def __init__(self, height: int, width: int, margin: int = 2, tol: float = 0.01) -> None:
        self.depth = np.zeros((height, width), np.float32)
        self.rgb = np.zeros((height, width, 3), np.uint8)
        self.far_rgb = np.zeros((height, width, 3), np.uint8)
        self._far_seen = np.zeros((height, width), bool)
        self.margin, self.tol = margin, tol

    def update(self, rgb: np.ndarray, depth: np.ndarray, labels: np.ndarray, robot: np.ndarray) -> None:
        """Add a frame: ``labels (H, W)`` object ids (0 = none), ``robot`` ``bool (H, W)``."""
        import cv2

        kernel = np.ones((2 * self.margin + 1, 2 * self.margin + 1), np.uint8)
        near_robot = cv2.dilate(robot.astype(np.uint8), kernel) > 0
        background = (labels == 0) & ~near_robot
        seen = background & (depth > 0)
        seen &= (self.depth == 0) | (depth >= self.depth - self.tol)
        self.depth[seen] = depth[seen]
        self.rgb[seen] = rgb[seen]
        far = background & (depth <= 0)
        self.far_rgb[far] = rgb[far]
        self._far_seen |= far

    @property
    def far(self) -> np.ndarray:
        """``bool (H, W)``: background pixels seen only without depth."""
        return self._far_seen & (self.depth == 0)

    def points(self, K: np.ndarray, T_world_cam: np.ndarray) -> PointSet:
        """The fused background lifted to world-frame points."""
        points, pixels = depth_to_points(self.depth, K, T_world_cam)
        return PointSet(points, self.rgb.reshape(-1, 3)[pixels], pixels)
