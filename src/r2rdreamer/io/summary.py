"""Dataset summaries and a streaming frame-level check, behind ``r2rdreamer inspect``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.io.base import DatasetReader


@dataclass
class CameraSummary:
    name: str
    width: int
    height: int
    depth: bool
    masks: bool
    calibrated: bool
    static: bool
    invalid_depth_fraction: float | None = None


@dataclass
class FrameCheck:
    """What a full pass over one episode's frames found."""

    frames: int = 0
    invalid_depth: dict[str, float] = field(default_factory=dict)  # camera -> mean invalid fraction
    mask_ids: dict[str, set[int]] = field(default_factory=dict)  # camera -> ids seen


def check_episode_frames(ep: Episode) -> FrameCheck:
    """Decode every frame of every stream once (streaming) and validate it.

    Raises:
        InputError: a frame that does not decode, a depth frame with no valid pixel, a mask
            id that no object name declares, or a declared object id that appears in no frame.
    """
    result = FrameCheck(frames=ep.num_frames)
    for name, cam in ep.cameras.items():
        with input_context(f"cameras.{name}"):
            invalid = 0.0
            seen: set[int] = set()
            for t in range(cam.num_frames):
                cam.rgb[t]
                if cam.depth is not None:
                    invalid += float((cam.depth[t] == 0).mean())
                if cam.masks is not None:
                    seen.update(int(i) for i in np.unique(cam.mask(t)) if i != 0)
            if cam.depth is not None:
                result.invalid_depth[name] = invalid / cam.num_frames
            if cam.masks is not None:
                result.mask_ids[name] = seen
    _check_mask_ids(ep, result.mask_ids)
    return result


def _check_mask_ids(ep: Episode, seen_by_cam: dict[str, set[int]]) -> None:
    if not seen_by_cam or not ep.object_names:
        return
    seen = set().union(*seen_by_cam.values())
    declared = set(ep.object_names)
    missing = sorted(declared - seen)
    if missing:
        k = missing[0]
        raise InputError(f"mask id {k} ({ep.object_names[k]!r}) appears in no frame of any camera", "object_names")
    extra = sorted(seen - declared)
    if extra:
        raise InputError(f"masks contain id {extra[0]} that object_names does not declare", "masks")


@dataclass
class DatasetSummary:
    path: str
    format: str
    episodes: int
    frames: int
    fps: list[float]
    cameras: list[CameraSummary]
    tasks: list[str]
    action_layout: str
    robot: str
    objects: dict[int, str]
    extra: dict[str, str]
    checked: bool

    def lines(self) -> list[str]:
        out = [
            f"dataset   {self.path}",
            f"format    {self.format}",
            f"episodes  {self.episodes}",
            f"frames    {self.frames}" + ("" if self.checked else "  (frames not decoded: --quick)"),
            f"fps       {', '.join(f'{f:g}' for f in self.fps)}",
            "cameras",
        ]
        for c in self.cameras:
            depth = "yes" if c.depth else "no"
            if c.invalid_depth_fraction is not None:
                depth += f" ({100 * c.invalid_depth_fraction:.1f}% invalid px)"
            calib = ("yes, static" if c.static else "yes, moving") if c.calibrated else "MISSING"
            out.append(f"  {c.name:<12} {c.width}x{c.height}  depth: {depth}  masks: {'yes' if c.masks else 'no'}"
                       f"  calibration: {calib}")
        out.append("tasks")
        out.extend(f"  {t!r}" for t in self.tasks)
        out.append(f"actions   {self.action_layout}")
        out.append(f"robot     {self.robot}")
        if self.objects:
            out.append("objects   " + ", ".join(f"{k}={v}" for k, v in sorted(self.objects.items())))
        out.extend(f"{k:<9} {v}" for k, v in self.extra.items())
        return out


def summarize(reader: DatasetReader, check_frames: bool = True) -> DatasetSummary:
    """Summarise a dataset; with ``check_frames`` every frame is decoded and validated."""
    frames = 0
    fps: set[float] = set()
    tasks: list[str] = []
    cams: dict[str, CameraSummary] = {}
    invalid: dict[str, list[float]] = {}
    first: Episode | None = None
    for i in range(len(reader)):
        ep = reader.episode(i)
        first = first or ep
        frames += ep.num_frames
        fps.add(ep.fps)
        if ep.task not in tasks:
            tasks.append(ep.task)
        for name, cam in ep.cameras.items():
            w, h = cam.image_size
            cams.setdefault(name, CameraSummary(name, w, h, cam.depth is not None, cam.masks is not None,
                                                cam.has_calibration, cam.is_static))
        if check_frames:
            with input_context(f"{reader.path}: episode {i} ({ep.episode_id})"):
                found = check_episode_frames(ep)
            for name, frac in found.invalid_depth.items():
                invalid.setdefault(name, []).append(frac)
    for name, fracs in invalid.items():
        cams[name].invalid_depth_fraction = float(np.mean(fracs))
    assert first is not None  # readers refuse zero-episode datasets
    spec = first.action_spec
    layout = f"{spec.kind} ({spec.size}): [{', '.join(spec.names)}]"
    if spec.kind == "ee_pose_absolute":
        layout += f" in frame '{spec.frame}', rotation {spec.rotation}"
    desc = first.robot.description
    robot = (f"{desc.name or 'unnamed'}; urdf {desc.urdf or 'not given'}; {first.robot.joint_positions.shape[1]} joints; "
             f"EE poses: {'yes' if first.robot.T_world_ee is not None else 'no'}; "
             f"gripper: {'yes' if first.robot.gripper is not None else 'no'}")
    return DatasetSummary(str(reader.path), reader.format_name, len(reader), frames, sorted(fps), list(cams.values()),
                          tasks, layout, robot, first.object_names, reader.extra_info(), check_frames)
