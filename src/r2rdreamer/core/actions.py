"""Action layouts.

An ``ActionSpec`` records what each column of an episode's ``actions (T, D)`` means, so
that Diffusion Policy / pi0 loaders and our editing stage read the same thing. The default
is an absolute end-effector pose in the world (robot base) frame plus the gripper command:
``[x, y, z, rx, ry, rz, gripper]`` with an axis-angle rotation (metres, radians, gripper in
[0, 1], 0 = open).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.core.errors import InputError
from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.geometry.se3 import matrix_from_rot6d, rot6d_from_matrix

ActionKind = Literal["ee_pose_absolute", "joint_position", "unspecified"]
RotationFormat = Literal["axis_angle", "quat_xyzw", "rot6d"]

_ROT_DIMS: dict[str, int] = {"axis_angle": 3, "quat_xyzw": 4, "rot6d": 6}
_ROT_NAMES: dict[str, tuple[str, ...]] = {
    "axis_angle": ("rx", "ry", "rz"),
    "quat_xyzw": ("qx", "qy", "qz", "qw"),
    "rot6d": ("r00", "r10", "r20", "r01", "r11", "r21"),
}
GRIPPER_CLOSED = 0.5  # open/closed threshold of a gripper command (0 open .. 1 closed)
KINDS = ("ee_pose_absolute", "joint_position", "unspecified")



def gripper_closed(command):
    """Whether gripper commands (scalar or ``(*,)``, 0 open .. 1 closed) close the fingers:
    at or above ``GRIPPER_CLOSED``. The one rule every reader of a gripper command uses."""
    return np.asarray(command) >= GRIPPER_CLOSED

@dataclass(frozen=True)
class ActionSpec:
    """Layout of one action vector.

    Attributes:
        kind: ``ee_pose_absolute`` (EE pose in ``frame`` + optional gripper),
            ``joint_position`` (one target per joint in ``joint_names`` + optional gripper),
            or ``unspecified`` (a dataset we did not write and the user did not describe).
        rotation: rotation encoding of an ``ee_pose_absolute`` action; ``rot6d`` is the first
            two columns of the rotation matrix.
        frame: the frame EE poses are expressed in (the world = robot base frame).
        gripper: whether the last column is the gripper command in [0, 1].
        joint_names: joint order of a ``joint_position`` action.
        dim: action dimension of an ``unspecified`` action (derived for the other kinds).
    """

    kind: ActionKind = "ee_pose_absolute"
    rotation: RotationFormat = "axis_angle"
    frame: str = "world"
    gripper: bool = True
    joint_names: tuple[str, ...] = ()
    dim: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"unknown action kind {self.kind!r}; expected one of {KINDS}", "action_spec.kind")
        if self.rotation not in _ROT_DIMS:
            raise InputError(
                f"unknown rotation format {self.rotation!r}; expected one of {tuple(_ROT_DIMS)}",
                "action_spec.rotation",
            )
        if self.kind == "joint_position" and not self.joint_names:
            raise InputError("a joint_position action needs joint_names", "action_spec.joint_names")
        if self.kind == "unspecified" and (self.dim is None or self.dim <= 0):
            raise InputError("an unspecified action needs a positive dim", "action_spec.dim")
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def names(self) -> tuple[str, ...]:
        """Column names, e.g. ``("x", "y", "z", "rx", "ry", "rz", "gripper")``."""
        grip = ("gripper",) if self.gripper else ()
        if self.kind == "ee_pose_absolute":
            return ("x", "y", "z") + _ROT_NAMES[self.rotation] + grip
        if self.kind == "joint_position":
            return self.joint_names + grip
        return tuple(f"a{i}" for i in range(int(self.dim or 0)))

    @property
    def size(self) -> int:
        """Action dimension ``D``."""
        return len(self.names)

    def encode(self, T_world_ee: np.ndarray, gripper: np.ndarray | None) -> np.ndarray:
        """Encode EE poses ``(T, 4, 4)`` and gripper ``(T,)`` into actions ``(T, D)`` float64."""
        if self.kind != "ee_pose_absolute":
            raise ValueError(f"encode() needs an ee_pose_absolute spec, not {self.kind}")
        T_world_ee = np.asarray(T_world_ee, dtype=np.float64)
        rot = Rotation.from_matrix(T_world_ee[:, :3, :3])
        if self.rotation == "axis_angle":
            r = rot.as_rotvec()
        elif self.rotation == "quat_xyzw":
            r = rot.as_quat(canonical=True)
        else:
            r = rot6d_from_matrix(T_world_ee[:, :3, :3])
        cols = [T_world_ee[:, :3, 3], r]
        if self.gripper:
            if gripper is None:
                raise ValueError("this action spec has a gripper column but no gripper values were given")
            cols.append(np.asarray(gripper, dtype=np.float64).reshape(-1, 1))
        return np.concatenate(cols, axis=1)

    def decode(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Decode actions ``(T, D)`` into EE poses ``(T, 4, 4)`` and gripper ``(T,)`` (or None)."""
        if self.kind != "ee_pose_absolute":
            raise ValueError(f"decode() needs an ee_pose_absolute spec, not {self.kind}")
        a = np.asarray(actions, dtype=np.float64)
        k = _ROT_DIMS[self.rotation]
        r = a[:, 3 : 3 + k]
        if self.rotation == "axis_angle":
            R = Rotation.from_rotvec(r).as_matrix()
        elif self.rotation == "quat_xyzw":
            R = Rotation.from_quat(r).as_matrix()
        else:
            R = matrix_from_rot6d(r)
        T = np.zeros((len(a), 4, 4))
        T[:, :3, :3] = R
        T[:, :3, 3] = a[:, :3]
        T[:, 3, 3] = 1.0
        return T, (a[:, -1].copy() if self.gripper else None)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "frame": self.frame, "gripper": self.gripper, "names": list(self.names)}
        if self.kind == "ee_pose_absolute":
            d["rotation"] = self.rotation
        if self.kind == "joint_position":
            d["joint_names"] = list(self.joint_names)
        if self.kind == "unspecified":
            d["dim"] = self.dim
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ActionSpec":
        """From ``to_dict``'s mapping (``names``, when present, must match the layout)."""
        if not isinstance(d, dict):
            raise InputError("must be a mapping", "action_spec")
        spec = from_mapping(cls, {k: v for k, v in d.items() if k != "names"}, "action_spec")
        if "names" in d and tuple(d["names"]) != spec.names:
            raise InputError(f"names {d['names']} do not match the layout {list(spec.names)}", "action_spec.names")
        return spec
