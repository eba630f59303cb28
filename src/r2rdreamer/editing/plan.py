"""``EditPlan``: everything one augmented demo is made from, ready for the projection stage.

Frames are edited frames ``0..T'-1``; each shows source frame ``source_frames[t]``. Poses are
world-frame ``T_world_ee (4, 4)``; object transforms are world-frame rigid transforms applied
to the points lifted at the shown source frame (``P^ = X P``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.editing.trajectory import EditedSegment
from r2rdreamer.geometry.camera import TargetCamera


@dataclass(frozen=True)
class EditPlan:
    """One augmented demo.

    Attributes:
        source_episode, seed, source_index, augment_index: what the plan was drawn from; the
            plan is a function of these (and the config) alone.
        attempts: candidates drawn until this one passed; rejections: reason -> count (static
            rejections inside the sampler included); details: ``"reason: detail"`` -> count.
        object_ids / object_names: the task objects, in the order of ``object_transforms``.
        group_offsets: transform group -> sampled ``(x, y, z, roll, pitch, yaw)``.
        initial_transforms: object id -> ``(4, 4)`` transform of its initial pose.
        q_start: ``(J,)`` the robot's start configuration; camera: the target camera.
        segments: the edited segment table; parse: the source's skill segments by ``key``.
        source_frames ``(T',)``, states / commands ``(T', 4, 4)``, gripper_state /
        gripper_action ``(T',)``, joint_positions ``(T', J)``, object_transforms ``(T', K, 4, 4)``.
    """

    source_episode: str
    seed: int
    source_index: int
    augment_index: int
    attempts: int
    rejections: dict[str, int]
    object_ids: tuple[int, ...]
    object_names: tuple[str, ...]
    group_offsets: dict[str, tuple[float, ...]]
    initial_transforms: dict[int, np.ndarray]
    q_start: np.ndarray
    camera: TargetCamera
    segments: tuple[EditedSegment, ...]
    skill_objects: dict[int, dict[str, Any]]
    source_frames: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    gripper_state: np.ndarray
    gripper_action: np.ndarray
    joint_positions: np.ndarray
    object_transforms: np.ndarray
    details: dict[str, int] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return len(self.source_frames)

    def actions(self, spec: ActionSpec) -> np.ndarray:
        """Actions ``(T', D)`` in the source's layout: absolute EE poses (the commands), or joint
        targets (the next frame's joints) for a ``joint_position`` layout."""
        if spec.kind == "joint_position":
            # the command of frame t is where the arm is at t + 1
            q = np.concatenate([self.joint_positions[1:], self.joint_positions[-1:]])
            cols = [q] + ([self.gripper_action[:, None]] if spec.gripper else [])
            return np.concatenate(cols, axis=1)
        return spec.encode(self.commands, self.gripper_action)

    def initial_object_poses(self, source_poses: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Edited initial poses ``{name: T_world_obj}`` from the source's (e.g. recorded in a
        simulator); objects the plan does not know keep theirs."""
        out = {name: np.asarray(T, dtype=np.float64) for name, T in source_poses.items()}
        for k, name in zip(self.object_ids, self.object_names):
            if name in out:
                out[name] = self.initial_transforms[k] @ out[name]
        return out

    def _skill(self, key: int) -> dict[str, Any]:
        info = dict(self.skill_objects.get(key, {}))
        if "group" in info:
            info["group"] = self.group_label(info["group"])
        return info

    def group_label(self, root: str | None) -> str | None:
        """A transform group by name: its first object (``obj:1`` -> ``onion``) or the
        placement it was made for (``place:3`` -> ``table placement (segment 3)``)."""
        if root is None or not root.startswith("obj:"):
            return None if root is None else f"table placement (segment {root.split(':')[1]})"
        k = int(root.split(":")[1])
        return self.object_names[self.object_ids.index(k)] if k in self.object_ids else root

    def to_dict(self) -> dict[str, Any]:
        """Provenance of the plan (small: no per-frame arrays)."""
        return {
            "source_episode": self.source_episode, "seed": self.seed, "source_index": self.source_index,
            "augment_index": self.augment_index, "attempts": self.attempts, "rejections": dict(self.rejections),
            "rejection_details": dict(self.details),
            "group_offsets": {self.group_label(g): list(v) for g, v in self.group_offsets.items()},
            "initial_transforms": {self.object_names[j]: self.initial_transforms[k].tolist()
                                   for j, k in enumerate(self.object_ids)},
            "q_start": self.q_start.tolist(),
            "camera": {"K": self.camera.K.tolist(), "T_world_cam": self.camera.T_world_cam.tolist(),
                       "size": list(self.camera.size)},
            "segments": [{"kind": s.kind, "frames": [s.start, s.end], "source_frames": [s.source_start, s.source_end],
                          "lift": s.lift, **self._skill(s.key)} for s in self.segments],
            "num_frames": self.num_frames,
        }
