"""The episode data model: one demonstration, as every stage sees it.

Frames: world = robot base frame; ``T_world_cam`` maps camera (OpenCV axes) coordinates into
the world; ``T_world_ee`` maps end-effector coordinates into the world. Units: metres,
seconds, radians. Images are ``Frames`` (lazy): nothing here forces an episode into memory.
All arrays are validated on construction; errors are ``InputError`` naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from r2rdreamer import __version__
from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.core.frames import DepthFrames, Frames
from r2rdreamer.geometry import check_intrinsics, check_transforms

MAX_PLAUSIBLE_DEPTH_M = 20.0  # a median valid depth above this is almost surely millimetres


@dataclass(frozen=True)
class CameraStream:
    """One camera of an episode.

    Attributes:
        name: camera name (stable across episodes, e.g. ``"front"``).
        rgb: ``uint8 (H, W, 3)`` frames.
        K: ``(3, 3)`` pinhole intrinsics in pixels, or None when uncalibrated.
        T_world_cam: ``(T, 4, 4)`` camera pose per frame (static cameras repeat it),
            or None when uncalibrated. A single ``(4, 4)`` is broadcast to all frames.
        depth: ``float32 (H, W)`` metres, 0 = invalid (wrapped in ``DepthFrames``), or None.
        masks: ``uint16 (H, W)`` object label images, 0 = background, or None.
    """

    name: str
    rgb: Frames
    K: np.ndarray | None = None
    T_world_cam: np.ndarray | None = None
    depth: Frames | None = None
    masks: Frames | None = None

    def __post_init__(self) -> None:
        n = len(self.rgb)
        shape = tuple(self.rgb.frame_shape)
        if len(shape) != 3 or shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise InputError(f"rgb frames must be uint8 (H, W, 3), got {self.rgb.dtype} {shape}", "rgb")
        if self.K is not None:
            object.__setattr__(self, "K", check_intrinsics(self.K, "K"))
        if self.T_world_cam is not None:
            T = check_transforms(self.T_world_cam, "T_world_cam")
            if T.ndim == 2:
                T = np.broadcast_to(T, (n, 4, 4))
            if T.shape != (n, 4, 4):
                raise InputError(f"has {T.shape[0]} poses for {n} frames", "T_world_cam")
            object.__setattr__(self, "T_world_cam", T)
        if self.depth is not None:
            depth = self.depth if isinstance(self.depth, DepthFrames) else DepthFrames(self.depth, "depth")
            if len(depth) != n:
                raise InputError(f"has {len(depth)} frames but rgb has {n}", "depth")
            if tuple(depth.frame_shape) != shape[:2]:
                raise InputError(f"frame shape {depth.frame_shape} differs from rgb {shape[:2]}", "depth")
            object.__setattr__(self, "depth", depth)
        if self.masks is not None:
            mshape = tuple(self.masks.frame_shape)
            if mshape not in (shape[:2], shape[:2] + (1,)) or not np.issubdtype(self.masks.dtype, np.integer):
                raise InputError(f"masks must be integer (H, W) = {shape[:2]}, got {self.masks.dtype} {mshape}", "masks")
            if len(self.masks) != n:
                raise InputError(f"has {len(self.masks)} frames but rgb has {n}", "masks")

    @property
    def num_frames(self) -> int:
        return len(self.rgb)

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        h, w = self.rgb.frame_shape[:2]
        return int(w), int(h)

    @property
    def has_calibration(self) -> bool:
        return self.K is not None and self.T_world_cam is not None

    @property
    def is_static(self) -> bool:
        """True when ``T_world_cam`` is the same in every frame."""
        if self.T_world_cam is None:
            return True
        return bool(np.abs(self.T_world_cam - self.T_world_cam[0]).max() < 1e-9)

    def mask(self, t: int) -> np.ndarray:
        """Label image of frame ``t`` as ``uint16 (H, W)``."""
        if self.masks is None:
            raise InputError("camera has no masks", self.name)
        m = np.asarray(self.masks[t])
        return (m[..., 0] if m.ndim == 3 else m).astype(np.uint16, copy=False)


@dataclass(frozen=True)
class RobotDescription:
    """Which robot produced the episode: URDF path, base / EE links, joint order."""

    name: str | None = None
    urdf: str | None = None
    base_link: str | None = None
    ee_link: str | None = None
    joint_names: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "urdf": self.urdf, "base_link": self.base_link,
                "ee_link": self.ee_link, "joint_names": list(self.joint_names)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RobotDescription":
        """From ``to_dict``'s mapping (a null ``joint_names`` is no names)."""
        if isinstance(d, dict) and d.get("joint_names", ()) is None:
            d = {k: v for k, v in d.items() if k != "joint_names"}
        return from_mapping(cls, d, "robot")


@dataclass(frozen=True)
class RobotStream:
    """Proprioception per frame.

    Attributes:
        joint_positions: ``(T, J)`` radians (or metres for prismatic joints).
        T_world_ee: ``(T, 4, 4)`` end-effector pose, or None when unknown (FK can fill it).
        gripper: ``(T,)`` command in [0, 1] (0 = open, 1 = closed), or None when unknown.
    """

    description: RobotDescription
    joint_positions: np.ndarray
    T_world_ee: np.ndarray | None = None
    gripper: np.ndarray | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.joint_positions, dtype=np.float64)
        if q.ndim != 2:
            raise InputError(f"must be (T, J), got shape {q.shape}", "joint_positions")
        if not np.isfinite(q).all():
            raise InputError("has non-finite values", "joint_positions")
        names = self.description.joint_names
        if names and len(names) != q.shape[1]:
            raise InputError(f"has {q.shape[1]} joints but the robot names {len(names)}", "joint_positions")
        object.__setattr__(self, "joint_positions", q)
        if self.T_world_ee is not None:
            T = check_transforms(self.T_world_ee, "T_world_ee")
            if T.shape != (len(q), 4, 4):
                raise InputError(f"has shape {T.shape}, expected ({len(q)}, 4, 4)", "T_world_ee")
            object.__setattr__(self, "T_world_ee", T)
        if self.gripper is not None:
            g = np.asarray(self.gripper, dtype=np.float64).reshape(-1)
            if g.shape != (len(q),):
                raise InputError(f"has {g.size} values for {len(q)} frames", "gripper")
            if not np.isfinite(g).all() or g.min() < -1e-6 or g.max() > 1 + 1e-6:
                raise InputError("gripper command must be finite and in [0, 1] (0 = open, 1 = closed)", "gripper")
            object.__setattr__(self, "gripper", np.clip(g, 0.0, 1.0))

    @property
    def num_frames(self) -> int:
        return len(self.joint_positions)


@dataclass(frozen=True)
class Provenance:
    """Where an episode came from. Augmented episodes carry their sampled edits in ``extra``."""

    source: str | None = None
    source_episode: str | None = None
    seed: int | None = None
    tool_version: str = __version__
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "source_episode": self.source_episode, "seed": self.seed,
                "tool_version": self.tool_version, "extra": self.extra}

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> "Provenance":
        """From ``to_dict``'s mapping. Keys another version may add are ignored: provenance is
        a record of the past, not an input to validate."""
        known = {f.name for f in fields(cls)}
        d = {k: v for k, v in (d or {}).items() if k in known and v is not None}
        return from_mapping(cls, d, "provenance")


@dataclass(frozen=True)
class Episode:
    """One demonstration: language, cameras, robot state, actions and provenance.

    Attributes:
        episode_id: stable id within its dataset (e.g. ``"episode_000003"``).
        task: language instruction.
        fps: frames per second.
        cameras: camera streams by name; all have ``num_frames`` frames.
        robot: proprioception, ``num_frames`` rows.
        actions: ``(T, D)`` float64, laid out as ``action_spec`` says.
        object_names: label id (1..K) -> object name for the cameras' masks.
    """

    episode_id: str
    task: str
    fps: float
    cameras: dict[str, CameraStream]
    robot: RobotStream
    actions: np.ndarray
    action_spec: ActionSpec = field(default_factory=ActionSpec)
    object_names: dict[int, str] = field(default_factory=dict)
    provenance: Provenance = field(default_factory=Provenance)

    def __post_init__(self) -> None:
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InputError(f"fps must be positive, got {self.fps}", "fps")
        if not self.cameras:
            raise InputError("episode has no camera", "cameras")
        n = self.robot.num_frames
        if n == 0:
            raise InputError("episode is empty (0 frames)")
        for name, cam in self.cameras.items():
            if cam.num_frames != n:
                raise InputError(f"has {cam.num_frames} frames but the robot stream has {n}", f"cameras.{name}")
        a = np.asarray(self.actions, dtype=np.float64)
        if a.ndim != 2 or len(a) != n:
            raise InputError(f"must be ({n}, D), got shape {a.shape}", "actions")
        if a.shape[1] != self.action_spec.size:
            raise InputError(f"has {a.shape[1]} columns but action_spec lays out {self.action_spec.size}", "actions")
        if not np.isfinite(a).all():
            raise InputError("has non-finite values", "actions")
        object.__setattr__(self, "actions", a)
        ids = {int(k): str(v) for k, v in self.object_names.items()}
        if any(k <= 0 or k > 65535 for k in ids):
            raise InputError("object ids must be in 1..65535 (0 is background)", "object_names")
        object.__setattr__(self, "object_names", ids)
        self._check_depth_units()

    @property
    def num_frames(self) -> int:
        return self.robot.num_frames

    def _check_depth_units(self) -> None:
        """Catch millimetre depth passed as metres, from the first frame of each depth stream."""
        for cam in self.cameras.values():
            if cam.depth is None:
                continue
            d = cam.depth[0]
            valid = d[d > 0]
            if valid.size and float(np.median(valid)) > MAX_PLAUSIBLE_DEPTH_M:
                raise InputError(f"median depth {float(np.median(valid)):.1f} is implausible for metres (depth looks like "
                                 "millimetres; multiply by 0.001)", f"cameras.{cam.name}.depth")
