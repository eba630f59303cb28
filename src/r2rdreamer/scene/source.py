"""One source episode's camera prepared for editing, in two streaming passes.

``SourceScene.prepare()`` reads every frame once (constant memory): it fuses the static
background and learns the arm's colours. ``SourceScene.frame(t)`` then lifts frame ``t`` on
demand, and ``SourceScene.objects(t)`` its task objects alone (cached on disk when the scene
has an ``ObjectCache``: what re-projecting a source many times needs). Nothing holds more than
one frame, so memory does not grow with episode length.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.robot.appearance import RobotAppearance
from r2rdreamer.robot.model import PosedSurface, RobotModel
from r2rdreamer.scene.cache import ObjectCache
from r2rdreamer.scene.lift import FusedEnvironment, LiftedFrame, PointSet, lift_frame, lift_objects, robot_mask


@dataclass(frozen=True)
class SourceFrame:
    """Frame ``t`` of the source camera, lifted.

    Attributes:
        rgb, depth, labels: the source images (``uint8 (H, W, 3)``, ``float32 (H, W)`` m,
            ``uint16 (H, W)`` object ids, 0 = none).
        lifted: objects, environment and robot mask of this frame (world frame).
        robot: the arm's surface samples posed at this frame's joints (world frame).
        joint_positions, gripper: the source arm's state.
    """

    t: int
    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    lifted: LiftedFrame
    robot: PosedSurface
    joint_positions: np.ndarray
    gripper: float


@dataclass(frozen=True)
class PreparedScene:
    """What ``SourceScene.prepare()`` learnt, to hand to another process (picklable): the fused
    background (None for a moving camera or without fusion), its points (world frame) and the
    arm's colours."""

    fused: FusedEnvironment | None
    background: PointSet | None
    appearance: RobotAppearance


class SourceScene:
    """A calibrated RGB-D camera of one episode plus the arm's model.

    Args:
        episode: the source episode (its camera needs ``K``, ``T_world_cam`` and depth; masks
            are optional: without them there are no task objects).
        camera: the camera name (default: the episode's first camera).
        robot: the arm's model (joint order of ``episode.robot``).
        fuse_environment: fill the background behind the arm and moving objects from other
            frames (static cameras only; ignored for a moving camera).
        cache: where ``objects(t)`` keeps what it lifted (None: lift every time).
    """

    def __init__(self, episode: Episode, robot: RobotModel, camera: str | None = None,
                 fuse_environment: bool = True, cache: ObjectCache | None = None) -> None:
        name = camera or next(iter(episode.cameras))
        if name not in episode.cameras:
            raise InputError(f"no camera {name!r} (have {sorted(episode.cameras)})", episode.episode_id)
        cam = episode.cameras[name]
        if not cam.has_calibration:
            raise InputError("camera has no calibration (K and T_world_cam are needed to lift it)",
                             f"{episode.episode_id}: cameras.{name}")
        if cam.depth is None:
            raise InputError("camera has no depth", f"{episode.episode_id}: cameras.{name}")
        self.episode, self.camera, self.robot = episode, cam, robot
        w, h = cam.image_size
        self.fused = FusedEnvironment(h, w) if fuse_environment and cam.is_static else None
        self.appearance = RobotAppearance(robot.samples.colors)
        self._background: PointSet | None = None
        self.cache = cache
        self.prepared = False

    @property
    def num_frames(self) -> int:
        return self.camera.num_frames

    @property
    def K(self) -> np.ndarray:
        return self.camera.K

    def T_world_cam(self, t: int) -> np.ndarray:
        return self.camera.T_world_cam[t]

    def _labels(self, t: int) -> np.ndarray:
        w, h = self.camera.image_size
        return self.camera.mask(t) if self.camera.masks is not None else np.zeros((h, w), np.uint16)

    def arm_state(self, t: int) -> tuple[np.ndarray, float]:
        """The source arm's joints ``(J,)`` and gripper state at frame ``t``."""
        g = self.episode.robot.gripper
        return self.episode.robot.joint_positions[t], float(g[t]) if g is not None else 0.0

    def _arm(self, t: int) -> tuple[np.ndarray, float, PosedSurface]:
        q, gripper = self.arm_state(t)
        return q, gripper, self.robot.surface_points(q, gripper)

    def prepare(self, stride: int = 1) -> "SourceScene":
        """Pass over every ``stride``-th frame: fuse the background, learn the arm's colours."""
        K = self.K
        for t in range(0, self.num_frames, stride):
            rgb, depth, labels = self.camera.rgb[t], self.camera.depth[t], self._labels(t)
            _, _, surface = self._arm(t)
            T = self.T_world_cam(t)
            robot = robot_mask(surface.points, depth, K, T)
            if self.fused is not None:
                self.fused.update(rgb, depth, labels, robot)
            self.appearance.observe(surface.points, rgb, depth, K, T, surface.normals)
        if self.fused is not None:
            self._background = self.fused.points(K, self.T_world_cam(0))
        self.prepared = True
        return self

    def prepared_state(self) -> PreparedScene:
        """What ``prepare()`` learnt (``restore`` gives it to a scene of the same episode)."""
        if not self.prepared:
            raise RuntimeError("call prepare() first")
        return PreparedScene(self.fused, self._background, self.appearance)

    def restore(self, state: PreparedScene) -> "SourceScene":
        """Take what ``prepare()`` learnt on the same episode elsewhere instead of reading it again."""
        self.fused, self._background, self.appearance = state.fused, state.background, state.appearance
        self.prepared = True
        return self

    @property
    def background(self) -> PointSet | None:
        """The fused static background (world frame), or None (moving camera or not fused)."""
        if not self.prepared:
            raise RuntimeError("call prepare() first")
        return self._background

    def frame(self, t: int) -> SourceFrame:
        """Lift frame ``t``."""
        if not 0 <= t < self.num_frames:
            raise IndexError(f"frame {t} outside 0..{self.num_frames - 1}")
        rgb, depth, labels = self.camera.rgb[t], self.camera.depth[t], self._labels(t)
        q, gripper, surface = self._arm(t)
        T = self.T_world_cam(t)
        robot = robot_mask(surface.points, depth, self.K, T)
        lifted = lift_frame(rgb, depth, labels, self.K, T, robot)
        return SourceFrame(t, rgb, depth, labels, lifted, surface, q, gripper)

    def objects(self, t: int) -> dict[int, PointSet]:
        """The task objects lifted at frame ``t`` (world frame; robot pixels excluded), the
        same as ``frame(t).lifted.objects``; read from the cache when it holds them."""
        if not 0 <= t < self.num_frames:
            raise IndexError(f"frame {t} outside 0..{self.num_frames - 1}")
        cached = self.cache.get(t) if self.cache is not None else None
        if cached is not None:
            return cached
        rgb, depth, labels = self.camera.rgb[t], self.camera.depth[t], self._labels(t)
        _, _, surface = self._arm(t)
        T = self.T_world_cam(t)
        objects = lift_objects(rgb, depth, labels, self.K, T, robot_mask(surface.points, depth, self.K, T))
        if self.cache is not None:
            self.cache.put(t, objects)
        return objects

    def frames(self) -> Iterator[SourceFrame]:
        for t in range(self.num_frames):
            yield self.frame(t)
