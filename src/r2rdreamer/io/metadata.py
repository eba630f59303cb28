"""JSON metadata shared by the formats: calibration, robot, action layout, objects.

The same schema serves three purposes: our LeRobot sidecar (``meta/r2rdreamer.json``), the
``episode.json`` of the folder format, and a user's calibration file (YAML or JSON) passed
with ``--calibration`` for datasets we did not write. See ``docs/formats.md``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.episode import CameraStream, Episode, RobotDescription
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.geometry.camera import scaled_intrinsics


def as_matrix(value: Any, shape: tuple[int, ...], field_name: str) -> np.ndarray:
    """Parse a nested list into a float64 array of ``shape`` (-1 = any length)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("is not a numeric array", field_name) from None
    if arr.ndim != len(shape) or any(s not in (-1, a) for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ")"
        raise InputError(f"must have shape {want}, got {arr.shape}", field_name)
    return arr


def as_positive_number(value: Any, field_name: str) -> float:
    """Parse a positive finite number (``fps``, a scale); ``InputError`` naming the field otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise InputError(f"must be a positive number, got {value!r}", field_name)
    return float(value)


@dataclass(frozen=True)
class CameraEntry:
    """One camera as a metadata file writes it: ``K`` (3x3), ``T_world_cam`` (4x4 or per
    frame), the LeRobot feature keys of its streams, and the ``width`` / ``height`` (px) ``K``
    was calibrated at."""

    K: Any = None
    T_world_cam: Any = None
    rgb_key: str | None = None
    depth_key: str | None = None
    masks_key: str | None = None
    width: int | None = None
    height: int | None = None


@dataclass(frozen=True)
class MetaFile:
    """The keys of a metadata file (sidecar, ``episode.json``, ``--calibration``); robot,
    action layout and object names are parsed by their own types."""

    cameras: dict[str, CameraEntry] = field(default_factory=dict)
    robot: Any = None
    action_spec: Any = None
    objects: Any = None
    format_version: int | None = None


ASPECT_TOL = 0.01  # relative aspect-ratio difference under which a calibration is a resize of the stream


@dataclass(frozen=True)
class CameraCalibration:
    """Calibration of one camera. ``T_world_cam`` is ``(4, 4)`` (static) or ``(T, 4, 4)``;
    ``size``: the ``(width, height)`` in pixels ``K`` was calibrated at (None: the stream's)."""

    K: np.ndarray | None = None
    T_world_cam: np.ndarray | None = None
    keys: dict[str, str] = field(default_factory=dict)  # LeRobot feature keys: rgb/depth/masks
    size: tuple[int, int] | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {}
        if self.K is not None:
            d["K"] = np.asarray(self.K).tolist()
        if self.T_world_cam is not None:
            d["T_world_cam"] = np.asarray(self.T_world_cam).tolist()
        if self.size is not None:
            d["width"], d["height"] = int(self.size[0]), int(self.size[1])
        d.update({f"{k}_key": v for k, v in self.keys.items()})
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None, where: str) -> "CameraCalibration":
        return cls.from_entry(from_mapping(CameraEntry, d, where), where)

    @classmethod
    def from_entry(cls, entry: CameraEntry, where: str) -> "CameraCalibration":
        K = as_matrix(entry.K, (3, 3), f"{where}.K") if entry.K is not None else None
        T = None
        if entry.T_world_cam is not None:
            T = np.asarray(entry.T_world_cam, dtype=np.float64)
            T = as_matrix(T, (4, 4) if T.ndim == 2 else (-1, 4, 4), f"{where}.T_world_cam")
        keys = {k: v for k, v in (("rgb", entry.rgb_key), ("depth", entry.depth_key), ("masks", entry.masks_key))
                if v is not None}
        return cls(K, T, keys, _size(entry, where))

    def for_stream(self, image_size: tuple[int, int], where: str) -> np.ndarray | None:
        """``K`` for a stream of ``image_size = (width, height)``: as calibrated when the sizes
        agree (or the calibration gives none), scaled when the stream is the calibrated image
        resized (same aspect ratio), refused (``InputError`` naming ``where.width``) otherwise:
        a crop or another sensor mode cannot be told from a resize."""
        if self.K is None or self.size is None or tuple(self.size) == tuple(image_size):
            return self.K
        (cw, ch), (w, h) = self.size, image_size
        if abs((cw / ch) / (w / h) - 1.0) > ASPECT_TOL:
            raise InputError(f"the calibration is for {cw}x{ch} px but the stream is {w}x{h} px (another aspect "
                             f"ratio: calibrate at the stream's resolution)", f"{where}.width")
        return scaled_intrinsics(self.K, (cw, ch), (w, h))


@dataclass(frozen=True)
class DatasetMeta:
    """Dataset-level metadata: per-camera calibration, robot, action layout, object names.

    ``extra`` holds format-specific mappings (e.g. LeRobot state columns) verbatim.
    """

    cameras: dict[str, CameraCalibration] = field(default_factory=dict)
    robot: RobotDescription | None = None
    action_spec: ActionSpec | None = None
    object_names: dict[int, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"cameras": {n: c.to_dict() for n, c in self.cameras.items()}}
        if self.robot is not None:
            d["robot"] = self.robot.to_dict()
        if self.action_spec is not None:
            d["action_spec"] = self.action_spec.to_dict()
        d["objects"] = {str(k): v for k, v in sorted(self.object_names.items())}
        d.update(self.extra)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], extra_keys: tuple[str, ...] = ()) -> "DatasetMeta":
        """From a metadata mapping (``MetaFile``'s keys plus the format's ``extra_keys``, kept verbatim)."""
        if not isinstance(d, dict):
            raise InputError("metadata must be a mapping")
        extra = {k: d[k] for k in extra_keys if k in d}
        entry = from_mapping(MetaFile, {k: v for k, v in d.items() if k not in extra_keys}, "")
        cameras = {name: CameraCalibration.from_entry(c, f"cameras.{name}") for name, c in entry.cameras.items()}
        with input_context("robot"):
            robot = RobotDescription.from_dict(entry.robot) if entry.robot else None
        spec = ActionSpec.from_dict(entry.action_spec) if entry.action_spec else None
        objects = parse_object_names(entry.objects or {})
        return cls(cameras, robot, spec, objects, extra)

    def merged(self, override: "DatasetMeta | None") -> "DatasetMeta":
        """This metadata with every field that ``override`` sets replaced by its value."""
        if override is None:
            return self
        cameras = dict(self.cameras)
        for name, cal in override.cameras.items():
            base = cameras.get(name, CameraCalibration())
            cameras[name] = CameraCalibration(
                cal.K if cal.K is not None else base.K,
                cal.T_world_cam if cal.T_world_cam is not None else base.T_world_cam,
                {**base.keys, **cal.keys},
                cal.size if cal.K is not None else base.size,  # the size belongs to the K it came with
            )
        return DatasetMeta(
            cameras,
            override.robot or self.robot,
            override.action_spec or self.action_spec,
            override.object_names or self.object_names,
            {**self.extra, **override.extra},
        )


def frames_size(rgb) -> tuple[int, int]:
    """``(width, height)`` of an RGB frame sequence (``Frames.frame_shape`` is ``(H, W, 3)``)."""
    h, w = rgb.frame_shape[:2]
    return int(w), int(h)


def _size(entry: CameraEntry, where: str) -> tuple[int, int] | None:
    """``(width, height)`` of a camera entry: both or neither, positive."""
    if entry.width is None and entry.height is None:
        return None
    if entry.width is None or entry.height is None:
        raise InputError("width and height come together", f"{where}.{'height' if entry.height is None else 'width'}")
    for key, v in (("width", entry.width), ("height", entry.height)):
        if v <= 0:
            raise InputError(f"must be a positive integer (pixels), got {v!r}", f"{where}.{key}")
    return entry.width, entry.height


def parse_object_names(raw: Any) -> dict[int, str]:
    if not isinstance(raw, dict):
        raise InputError("must map label ids to names", "objects")
    try:
        return {int(k): str(v) for k, v in raw.items()}
    except ValueError:
        raise InputError("label ids must be integers", "objects") from None


def load_structured_file(path: Path) -> dict[str, Any]:
    """Read a YAML or JSON mapping, raising ``InputError`` naming the file on any problem."""
    path = Path(path)
    if path.is_dir():
        raise InputError("is a directory, not a YAML or JSON file", str(path))
    if not path.is_file():
        raise InputError("file not found", str(path))
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, yaml.YAMLError) as err:
        raise InputError(f"cannot parse: {str(err).splitlines()[0]}", str(path)) from None
    if not isinstance(data, dict):
        raise InputError("must contain a mapping at top level", str(path))
    return data


def load_calibration(path: Path, extra_keys: tuple[str, ...] = ("lerobot",)) -> DatasetMeta:
    """Load a user calibration file (YAML/JSON, same schema as our sidecar)."""
    with input_context(path):
        return DatasetMeta.from_dict(load_structured_file(path), extra_keys)


def apply_meta(episode: Episode, meta: DatasetMeta | None) -> Episode:
    """Return ``episode`` with the calibration, robot, action layout and names that ``meta`` sets."""
    if meta is None:
        return episode
    cameras = {}
    for name, cam in episode.cameras.items():
        cal = meta.cameras.get(name)
        if cal is None:
            cameras[name] = cam
            continue
        K = cal.for_stream(cam.image_size, f"cameras.{name}") if cal.K is not None else cam.K
        with input_context(f"cameras.{name}"):
            cameras[name] = CameraStream(
                name, cam.rgb,
                K,
                cal.T_world_cam if cal.T_world_cam is not None else cam.T_world_cam,
                cam.depth, cam.masks,
            )
    robot = episode.robot
    if meta.robot is not None:
        robot = replace(robot, description=meta.robot)
    return replace(
        episode,
        cameras=cameras,
        robot=robot,
        action_spec=meta.action_spec or episode.action_spec,
        object_names=meta.object_names or episode.object_names,
    )


def camera_calibration(cam: CameraStream) -> CameraCalibration:
    """Calibration of ``cam`` with a single ``(4, 4)`` pose when the camera is static."""
    T = cam.T_world_cam
    if T is not None and cam.is_static:
        T = T[0]
    return CameraCalibration(cam.K, T, size=cam.image_size if cam.K is not None else None)
