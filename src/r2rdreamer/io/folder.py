"""Plain folder format, for any recorder that can dump frames (see ``docs/formats.md``).

Layout of one episode directory::

    episode.json                 task, fps, calibration, robot, actions, provenance
    rgb/<cam>/000000.png         uint8 RGB
    depth/<cam>/000000.png       uint16 millimetres, 0 = invalid   (or 000000.npy: float32 metres)
    masks/<cam>/000000.png       uint8/uint16 label image, 0 = background

A dataset is either one episode directory or a directory of episode directories.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.episode import CameraStream, Episode, Provenance, RobotDescription, RobotStream
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.frames import LoaderFrames
from r2rdreamer.io.base import DatasetReader, atomic_output
from r2rdreamer.io.metadata import (
    DatasetMeta,
    frames_size,
    apply_meta,
    as_matrix,
    as_positive_number,
    camera_calibration,
    load_structured_file,
)
from r2rdreamer.utils.images import read_image, write_image

FORMAT_VERSION = 1
EPISODE_FILE = "episode.json"
MM_PER_M = 1000.0
MAX_DEPTH_PNG_M = 65.535


def is_folder_dataset(path: Path) -> bool:
    return path.is_dir() and ((path / EPISODE_FILE).is_file() or any(path.glob(f"*/{EPISODE_FILE}")))


class FolderReader(DatasetReader):
    format_name = "folder"

    def __init__(self, path: Path, calibration: DatasetMeta | None = None) -> None:
        super().__init__(path)
        if not self.path.is_dir():
            raise InputError("not a directory", str(self.path))
        if (self.path / EPISODE_FILE).is_file():
            self.episode_dirs = [self.path]
        else:
            self.episode_dirs = sorted(p.parent for p in self.path.glob(f"*/{EPISODE_FILE}"))
        if not self.episode_dirs:
            raise InputError(f"dataset has zero episodes (no {EPISODE_FILE} found)", str(self.path))
        self.calibration = calibration

    def __len__(self) -> int:
        return len(self.episode_dirs)

    def episode(self, index: int) -> Episode:
        ep_dir = self.episode_dirs[index]
        meta_path = ep_dir / EPISODE_FILE
        doc = load_structured_file(meta_path)
        with input_context(meta_path):
            episode = _episode_from_doc(doc, ep_dir)
            return apply_meta(episode, self.calibration)


def _episode_from_doc(doc: dict[str, Any], ep_dir: Path) -> Episode:
    meta = DatasetMeta.from_dict(
        {k: doc[k] for k in ("cameras", "robot", "action_spec", "objects") if k in doc},
    )
    for key in ("task", "fps", "frames", "actions"):
        if key not in doc:
            raise InputError("missing required key", key)
    frames = doc["frames"]
    if not isinstance(frames, dict):
        raise InputError("must be a mapping", "frames")
    if not frames.get("joint_positions"):
        raise InputError("episode is empty (0 frames)", "frames.joint_positions")
    n_joints = len(meta.robot.joint_names) if meta.robot and meta.robot.joint_names else -1
    q = as_matrix(frames.get("joint_positions", []), (-1, n_joints), "frames.joint_positions")
    T_ee = as_matrix(frames["T_world_ee"], (-1, 4, 4), "frames.T_world_ee") if "T_world_ee" in frames else None
    grip = as_matrix(frames["gripper"], (-1,), "frames.gripper") if "gripper" in frames else None
    n = len(q)
    cameras = {}
    for name, cal in meta.cameras.items():
        with input_context(f"cameras.{name}"):
            rgb = _image_frames(ep_dir / "rgb" / name, n, "rgb")
        K = cal.for_stream(frames_size(rgb), f"cameras.{name}")
        with input_context(f"cameras.{name}"):
            cameras[name] = CameraStream(
                name=name,
                rgb=rgb,
                K=K,
                T_world_cam=cal.T_world_cam,
                depth=_depth_frames(ep_dir / "depth" / name, n),
                masks=_image_frames(ep_dir / "masks" / name, n, "masks", required=False),
            )
    spec = meta.action_spec or ActionSpec()
    with input_context("frames"):
        robot = RobotStream(meta.robot or RobotDescription(), q, T_ee, grip)
    return Episode(
        episode_id=str(doc.get("episode_id", ep_dir.name)),
        task=str(doc["task"]),
        fps=as_positive_number(doc["fps"], "fps"),
        cameras=cameras,
        robot=robot,
        actions=as_matrix(doc["actions"], (n, spec.size), "actions"),
        action_spec=spec,
        object_names=meta.object_names,
        provenance=Provenance.from_dict(doc.get("provenance")),
    )


def _frame_files(folder: Path, n: int, suffixes: tuple[str, ...], what: str) -> list[Path]:
    files = sorted(p for p in folder.iterdir() if p.suffix in suffixes) if folder.is_dir() else []
    if len(files) != n:
        raise InputError(f"{what} has {len(files)} frames but the episode has {n}", str(folder))
    return files


def _read_png(path: Path, flags: int) -> np.ndarray:
    img = read_image(path, flags)
    if img is None:
        raise InputError("cannot decode image (missing, truncated or corrupt)", str(path))
    return img


def _image_frames(folder: Path, n: int, kind: str, required: bool = True) -> LoaderFrames | None:
    if not required and not folder.is_dir():
        return None
    files = _frame_files(folder, n, (".png",), kind)
    if kind == "rgb":
        first = _read_png(files[0], cv2.IMREAD_COLOR)
        load = lambda t: cv2.cvtColor(_read_png(files[t], cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)  # noqa: E731
        return LoaderFrames(n, load, first.shape, np.uint8)
    first = _read_png(files[0], cv2.IMREAD_UNCHANGED)
    if first.ndim != 2:
        raise InputError("mask must be a single-channel label image", str(files[0]))
    load = lambda t: _read_png(files[t], cv2.IMREAD_UNCHANGED).astype(np.uint16)  # noqa: E731
    return LoaderFrames(n, load, first.shape, np.uint16)


def _depth_frames(folder: Path, n: int) -> LoaderFrames | None:
    if not folder.is_dir():
        return None
    files = _frame_files(folder, n, (".png", ".npy"), "depth")

    def load(t: int) -> np.ndarray:
        path = files[t]
        if path.suffix == ".npy":
            try:
                return np.load(path).astype(np.float32)
            except (OSError, ValueError, EOFError) as err:
                raise InputError(f"cannot read depth: {err}", str(path)) from None
        mm = _read_png(path, cv2.IMREAD_UNCHANGED)
        if mm.dtype != np.uint16:
            raise InputError(f"depth PNG must be uint16 millimetres, got {mm.dtype}", str(path))
        return mm.astype(np.float32) / MM_PER_M

    first = load(0)
    return LoaderFrames(n, load, first.shape[:2], np.float32)


def write_folder(episodes: Iterable[Episode], dst: Path, overwrite: bool = False, depth_format: str = "png") -> int:
    """Write episodes as ``dst/<episode_id>/`` directories; returns the episode count.

    Args:
        depth_format: ``png`` (uint16 millimetres, 1 mm steps, max 65.535 m) or ``npy``
            (float32 metres, lossless).
    """
    if depth_format not in ("png", "npy"):
        raise InputError(f"depth format must be png or npy, got {depth_format!r}", "depth_format")
    count = 0
    with atomic_output(Path(dst), overwrite) as tmp:
        tmp.mkdir()
        for i, ep in enumerate(episodes):
            ep_dir = tmp / _episode_dir_name(ep, i)
            if ep_dir.exists():
                raise InputError(f"two episodes have the id {ep.episode_id!r}", str(dst))
            _write_episode(ep, ep_dir, depth_format)
            count += 1
    return count


def _episode_dir_name(ep: Episode, index: int) -> str:
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in ep.episode_id)
    return safe or f"episode_{index:06d}"


def _write_episode(ep: Episode, ep_dir: Path, depth_format: str) -> None:
    meta = DatasetMeta(
        cameras={n: camera_calibration(c) for n, c in ep.cameras.items()},
        robot=ep.robot.description,
        action_spec=ep.action_spec,
        object_names=ep.object_names,
    )
    frames: dict[str, Any] = {"joint_positions": ep.robot.joint_positions.tolist()}
    if ep.robot.T_world_ee is not None:
        frames["T_world_ee"] = ep.robot.T_world_ee.tolist()
    if ep.robot.gripper is not None:
        frames["gripper"] = ep.robot.gripper.tolist()
    for name, cam in ep.cameras.items():
        _write_camera(cam, ep_dir, name, depth_format)
    doc = {"format_version": FORMAT_VERSION, "episode_id": ep.episode_id, "task": ep.task, "fps": ep.fps,
           **meta.to_dict(), "frames": frames, "actions": ep.actions.tolist(),
           "provenance": ep.provenance.to_dict()}
    (ep_dir / EPISODE_FILE).write_text(json.dumps(doc, indent=1))


def _write_camera(cam: CameraStream, ep_dir: Path, name: str, depth_format: str) -> None:
    dirs = {k: ep_dir / k / name for k in ("rgb", "depth", "masks")}
    dirs["rgb"].mkdir(parents=True)
    if cam.depth is not None:
        dirs["depth"].mkdir(parents=True)
    if cam.masks is not None:
        dirs["masks"].mkdir(parents=True)
    for t in range(cam.num_frames):
        stem = f"{t:06d}"
        _imwrite(dirs["rgb"] / f"{stem}.png", cv2.cvtColor(np.ascontiguousarray(cam.rgb[t]), cv2.COLOR_RGB2BGR))
        if cam.depth is not None:
            depth = cam.depth[t]
            if depth_format == "npy":
                np.save(dirs["depth"] / f"{stem}.npy", depth)
            else:
                mm = np.where(depth <= MAX_DEPTH_PNG_M, np.rint(depth * MM_PER_M), 0).astype(np.uint16)
                _imwrite(dirs["depth"] / f"{stem}.png", mm)
        if cam.masks is not None:
            _imwrite(dirs["masks"] / f"{stem}.png", cam.mask(t))


def _imwrite(path: Path, img: np.ndarray) -> None:
    if not write_image(path, img):
        raise OSError(f"cannot write {path}")
