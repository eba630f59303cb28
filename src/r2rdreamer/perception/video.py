"""What a segmenter may read of one camera of an episode.

``VideoInput`` gives frame ``t``'s RGB, depth (metres, or None without a depth sensor), the
robot's pixels and the end-effector pose (world frame), from the arm's model and the camera's
calibration (None without them). The robot's pixels come from its URDF posed at the recorded
joints and rendered into the camera (``scene.lift.robot_mask``), widened by a few pixels where
the measured depth is not in front of the model: a tracker must never take the arm for an
object, and the thin fingers are where a one-pixel error hurts most.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.frames import Frames

ROBOT_DEPTH_TOL_M = 0.02  # measured depth this close to the posed model is the robot
ROBOT_MARGIN = 1 / 320  # the silhouette's widening where nothing is in front of the arm (of the width: 2 px at 640)
IN_FRONT_M = 0.01  # measured depth this far in front of the arm is not the arm


@dataclass
class VideoInput:
    """One camera stream of an episode (see the module docstring).

    Attributes:
        rgb: ``uint8 (H, W, 3)`` frames; depth: ``float32 (H, W)`` metres (0 = invalid) or None.
        K: ``(3, 3)`` intrinsics or None; T_world_cam: ``(T, 4, 4)`` or None.
        robot: the arm's model (``RobotModel``) or None; joints ``(T, J)``, gripper ``(T,)``.
        truth: the dataset's own masks (``uint16 (H, W)``), or None.
    """

    rgb: Frames
    depth: Frames | None = None
    K: np.ndarray | None = None
    T_world_cam: np.ndarray | None = None
    robot: object | None = None
    joints: np.ndarray | None = None
    gripper: np.ndarray | None = None
    truth: Frames | None = None

    @classmethod
    def from_episode(cls, episode: Episode, camera: str | None = None, robot=None) -> "VideoInput":
        """Camera ``camera`` (default: the first) of ``episode``; ``robot`` is its arm's model."""
        name = camera or next(iter(episode.cameras))
        if name not in episode.cameras:
            raise InputError(f"no camera {name!r} (have {sorted(episode.cameras)})", "--camera")
        cam = episode.cameras[name]
        calibrated = cam.has_calibration
        g = episode.robot.gripper
        return cls(cam.rgb, cam.depth, cam.K if calibrated else None, cam.T_world_cam if calibrated else None,
                   robot if calibrated else None, episode.robot.joint_positions,
                   np.zeros(episode.num_frames) if g is None else np.asarray(g, np.float64), cam.masks)

    @property
    def num_frames(self) -> int:
        return len(self.rgb)

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` px."""
        h, w = self.rgb.frame_shape[:2]
        return w, h

    @property
    def has_geometry(self) -> bool:
        """Depth and calibration are there: objects can be tracked in 3D."""
        return self.depth is not None and self.K is not None and self.T_world_cam is not None

    def robot_pixels(self, t: int, depth: np.ndarray | None = None, fingers: bool = True) -> np.ndarray:
        """``bool (H, W)``: the arm's pixels at frame ``t`` (all False without its model);
        ``fingers=False`` leaves out the links the gripper command moves (see
        ``RobotModel.finger_samples``: what a closed command's model covers may be the held object)."""
        w, h = self.size
        if self.robot is None or self.K is None:
            return np.zeros((h, w), bool)
        depth = self.depth[t] if depth is None and self.depth is not None else depth
        model = self._robot_splat(t, fingers)
        if depth is None:
            return model.hit
        near = np.abs(depth - model.depth) < ROBOT_DEPTH_TOL_M
        robot = model.hit & (near | (depth <= 0))
        margin = int(round(ROBOT_MARGIN * w))
        if margin == 0:
            return robot
        k = 2 * margin + 1
        front = np.where(model.hit, model.depth, np.inf).astype(np.float32)
        front = cv2.erode(front, np.ones((k, k), np.uint8))  # nearest arm depth around each pixel
        wide = np.isfinite(front) & ~(depth < front - IN_FRONT_M)
        return robot | wide

    def robot_depth(self, t: int) -> np.ndarray:
        """``float32 (H, W)``: the arm's depth rendered from its model at frame ``t`` (m; 0
        where it is not; the arm's own z-buffer, blind to what may stand in front of it)."""
        if self.robot is None or self.K is None:
            raise InputError("the robot's depth needs its model and the camera's calibration")
        model = self._robot_splat(t)
        return np.where(model.hit, model.depth, 0.0).astype(np.float32)

    def _robot_splat(self, t: int, fingers: bool = True):
        from r2rdreamer.geometry.camera import transform_points
        from r2rdreamer.geometry.se3 import invert
        from r2rdreamer.geometry.zbuffer import splat

        points = self.robot.surface_points(self.joints[t], float(self.gripper[t])).points
        if not fingers:
            points = points[~self.robot.finger_samples]
        return splat(transform_points(invert(self.T_world_cam[t]), points), self.K, self.size, radius=1)

    def T_world_ee(self, t: int) -> np.ndarray | None:
        """``(4, 4)`` the end effector at frame ``t`` (world = robot base), or None."""
        if self.robot is None:
            return None
        return self.robot.T_base_ee(self.joints[t])
