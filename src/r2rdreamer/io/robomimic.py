"""robomimic-style HDF5 datasets (the layout robomimic, robosuite and MimicGen use).

Layout::

    data/                          attrs: total, env_args (JSON; ours adds an "r2rdreamer" block)
      demo_<k>/                    attrs: num_samples, camera_info (JSON), r2rdreamer_episode (JSON)
        obs/<cam>_image            (T, H, W, 3) uint8
        obs/<cam>_depth            (T, H, W, 1) float32 metres, 0 = invalid
        obs/<cam>_segmentation_instance   (T, H, W, 1) uint16 label image
        obs/<cam>_T_world_cam      (T, 4, 4) float64, only for moving cameras
        obs/robot0_joint_pos       (T, J)
        obs/robot0_eef_pos, obs/robot0_eef_quat   (T, 3), (T, 4) xyzw, world frame
        obs/robot0_gripper_command (T,) in [0, 1]
        actions                    (T, D)

``camera_info`` maps camera name -> ``{"intrinsics": K (3x3), "extrinsics": T_world_cam (4x4),
"width", "height"}``: the extrinsics are the camera pose in the world (robot base) frame.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.episode import CameraStream, Episode, Provenance, RobotDescription, RobotStream
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.frames import LoaderFrames
from r2rdreamer.geometry import matrix_from_pos_quat, pos_quat_from_matrix
from r2rdreamer.io.base import DatasetReader, atomic_output
from r2rdreamer.io.metadata import (CameraCalibration, DatasetMeta, apply_meta, as_matrix, camera_calibration,
                                    frames_size)

HDF5_SUFFIXES = (".hdf5", ".h5", ".he5")
_DEMO_RE = re.compile(r"^demo_(\d+)$")


def is_hdf5_dataset(path: Path) -> bool:
    return path.is_file() and (path.suffix.lower() in HDF5_SUFFIXES or h5py.is_hdf5(path))


class RobomimicReader(DatasetReader):
    format_name = "hdf5"

    def __init__(self, path: Path, calibration: DatasetMeta | None = None) -> None:
        super().__init__(path)
        if not self.path.is_file():
            raise InputError("file not found", str(self.path))
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as err:
            raise InputError(f"cannot open HDF5 (truncated or corrupt?): {err}", str(self.path)) from None
        if "data" not in self._file:
            raise InputError("no 'data' group: not a robomimic-style HDF5 dataset", str(self.path))
        data = self._file["data"]
        demos = [k for k in data.keys() if _DEMO_RE.match(k)]
        self.demo_keys = sorted(demos, key=lambda k: int(_DEMO_RE.match(k).group(1)))
        if not self.demo_keys:
            raise InputError("dataset has zero episodes (no data/demo_* group)", str(self.path))
        env_args = _json_attr(data, "env_args", str(self.path)) or {}
        block = env_args.get("r2rdreamer") if isinstance(env_args, dict) else None
        with input_context(f"{self.path}: data.attrs['env_args'].r2rdreamer"):
            self.meta = DatasetMeta.from_dict(block) if block else DatasetMeta()
        self.calibration = calibration

    def __len__(self) -> int:
        return len(self.demo_keys)

    def episode(self, index: int) -> Episode:
        key = self.demo_keys[index]
        with input_context(f"{self.path}: data/{key}"):
            try:
                return apply_meta(self._read_demo(self._file["data"][key]), self.calibration)
            except (OSError, KeyError) as err:
                raise InputError(f"cannot read (truncated or corrupt?): {err}") from None

    def _read_demo(self, demo: h5py.Group) -> Episode:
        if "obs" not in demo or "actions" not in demo:
            raise InputError("demo needs 'obs' and 'actions'")
        obs = demo["obs"]
        info = _json_attr(demo, "r2rdreamer_episode", "attrs['r2rdreamer_episode']") or {}
        cam_info = _json_attr(demo, "camera_info", "attrs['camera_info']") or {}
        actions = _read(demo["actions"])
        n = len(actions)
        if n == 0:
            raise InputError("episode is empty (0 frames)", "actions")
        cameras = {}
        for name in sorted(k[: -len("_image")] for k in obs.keys() if k.endswith("_image")):
            with input_context(f"obs/{name}_image"):
                cameras[name] = self._camera(obs, name, cam_info.get(name, {}))
        if not cameras:
            raise InputError("no obs/<cam>_image dataset", "obs")
        desc = self.meta.robot or RobotDescription()
        q = _read(obs["robot0_joint_pos"]) if "robot0_joint_pos" in obs else np.zeros((n, 0))
        T_ee = None
        if "robot0_eef_pos" in obs and "robot0_eef_quat" in obs:
            T_ee = matrix_from_pos_quat(_read(obs["robot0_eef_pos"]), _read(obs["robot0_eef_quat"]))
        grip = _read(obs["robot0_gripper_command"]) if "robot0_gripper_command" in obs else None
        spec = self.meta.action_spec or ActionSpec(kind="unspecified", dim=int(actions.shape[1]))
        with input_context("obs"):
            robot = RobotStream(desc, q, T_ee, grip)
        return Episode(
            episode_id=str(info.get("episode_id", demo.name.rsplit("/", 1)[-1])),
            task=str(info.get("task", demo.attrs.get("lang", ""))),
            fps=float(info.get("fps", demo.attrs.get("fps", 20.0))),
            cameras=cameras,
            robot=robot,
            actions=actions,
            action_spec=spec,
            object_names=self.meta.object_names,
            provenance=Provenance.from_dict(info.get("provenance")),
        )

    def _camera(self, obs: h5py.Group, name: str, info: dict[str, Any]) -> CameraStream:
        cal = self.meta.cameras.get(name, CameraCalibration())
        rgb = _h5_frames(obs[f"{name}_image"])
        K = as_matrix(info["intrinsics"], (3, 3), f"camera_info.{name}.intrinsics") if "intrinsics" in info \
            else cal.for_stream(frames_size(rgb), f"cameras.{name}")
        T = as_matrix(info["extrinsics"], (4, 4), f"camera_info.{name}.extrinsics") if "extrinsics" in info else cal.T_world_cam
        if f"{name}_T_world_cam" in obs:
            T = _read(obs[f"{name}_T_world_cam"])
        depth = obs.get(f"{name}_depth")
        masks = obs.get(f"{name}_segmentation_instance")
        return CameraStream(
            name=name,
            rgb=rgb,
            K=K,
            T_world_cam=T,
            depth=_h5_frames(depth) if depth is not None else None,
            masks=_h5_frames(masks, squeeze=True) if masks is not None else None,
        )


def _read(ds: h5py.Dataset) -> np.ndarray:
    return np.asarray(ds[()], dtype=np.float64)


def _h5_frames(ds: h5py.Dataset, squeeze: bool = False) -> LoaderFrames:
    shape = tuple(ds.shape[1:])
    if squeeze and len(shape) == 3 and shape[2] == 1:
        shape = shape[:2]

    def load(t: int) -> np.ndarray:
        try:
            frame = ds[t]
        except OSError as err:
            raise InputError(f"cannot read frame {t} (truncated or corrupt?): {err}", ds.name) from None
        return frame.reshape(shape)

    return LoaderFrames(ds.shape[0], load, shape, ds.dtype)


def _json_attr(obj: h5py.HLObject, key: str, where: str) -> Any:
    if key not in obj.attrs:
        return None
    raw = obj.attrs[key]
    try:
        return json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except json.JSONDecodeError as err:
        raise InputError(f"is not valid JSON: {err}", where) from None


def write_robomimic(episodes: Iterable[Episode], dst: Path, overwrite: bool = False) -> int:
    """Write episodes to one robomimic-style HDF5 file; returns the episode count."""
    count = total = 0
    meta: DatasetMeta | None = None
    with atomic_output(Path(dst), overwrite) as tmp:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            for i, ep in enumerate(episodes):
                meta = meta or DatasetMeta(robot=ep.robot.description, action_spec=ep.action_spec,
                                           object_names=ep.object_names)
                _write_demo(data.create_group(f"demo_{i}"), ep)
                count += 1
                total += ep.num_frames
            data.attrs["total"] = total
            env_args = {"env_name": "r2rdreamer", "type": 0, "env_kwargs": {},
                        "r2rdreamer": (meta or DatasetMeta()).to_dict()}
            data.attrs["env_args"] = json.dumps(env_args)
    return count


def _write_demo(g: h5py.Group, ep: Episode) -> None:
    g.attrs["num_samples"] = ep.num_frames
    info = {"episode_id": ep.episode_id, "task": ep.task, "fps": ep.fps, "provenance": ep.provenance.to_dict()}
    g.attrs["r2rdreamer_episode"] = json.dumps(info)
    cam_info = {}
    obs = g.create_group("obs")
    for name, cam in ep.cameras.items():
        cal = camera_calibration(cam)
        w, h = cam.image_size
        entry: dict[str, Any] = {"width": w, "height": h}
        if cal.K is not None:
            entry["intrinsics"] = cal.K.tolist()
        if cal.T_world_cam is not None and cal.T_world_cam.ndim == 2:
            entry["extrinsics"] = cal.T_world_cam.tolist()
        elif cal.T_world_cam is not None:
            obs.create_dataset(f"{name}_T_world_cam", data=cal.T_world_cam)
        cam_info[name] = entry
        _stream(obs, f"{name}_image", cam.rgb, (h, w, 3), np.uint8)
        if cam.depth is not None:
            _stream(obs, f"{name}_depth", cam.depth, (h, w, 1), np.float32)
        if cam.masks is not None:
            _stream(obs, f"{name}_segmentation_instance", cam.masks, (h, w, 1), np.uint16, cast=True)
    g.attrs["camera_info"] = json.dumps(cam_info)
    obs.create_dataset("robot0_joint_pos", data=ep.robot.joint_positions)
    if ep.robot.T_world_ee is not None:
        pos, quat = pos_quat_from_matrix(ep.robot.T_world_ee)
        obs.create_dataset("robot0_eef_pos", data=pos)
        obs.create_dataset("robot0_eef_quat", data=quat)
    if ep.robot.gripper is not None:
        obs.create_dataset("robot0_gripper_command", data=ep.robot.gripper)
    g.create_dataset("actions", data=ep.actions)


def _stream(obs: h5py.Group, key: str, frames, shape: tuple[int, ...], dtype, cast: bool = False) -> None:
    """Write frames one at a time into a chunked, compressed dataset (never the whole episode in memory)."""
    ds = obs.create_dataset(key, shape=(len(frames),) + shape, dtype=dtype, chunks=(1,) + shape, compression="lzf")
    for t in range(len(frames)):
        frame = np.asarray(frames[t])
        ds[t] = (frame.astype(dtype) if cast else frame).reshape(shape)
