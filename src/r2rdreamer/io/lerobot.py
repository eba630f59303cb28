"""LeRobot v3.0 datasets, through the real ``lerobot`` library (0.6.x).

Features we write (camera ``<cam>``, see ``docs/formats.md``):

* ``observation.images.<cam>``  RGB video
* ``observation.depth.<cam>``   depth-map video (``info.is_depth_map``; 12-bit lossless HEVC,
  linear quantisation over ``[0, depth_max]``: 1 mm steps for the default 4.095 m)
* ``observation.masks.<cam>``   uint16 label image (lossless PNG inside the parquet files)
* ``observation.cameras.<cam>.T_world_cam`` flattened 4x4, only for moving cameras
* ``observation.state``         joint positions + gripper command
* ``observation.ee_pose``       x, y, z, qx, qy, qz, qw of ``T_world_ee``
* ``action``                    laid out as the episode's ``ActionSpec``

Calibration, robot, action layout, object names and per-episode provenance go in the sidecar
``meta/r2rdreamer.json`` (lerobot drops unknown keys of ``meta/info.json``). A dataset without
the sidecar is read with the user's ``--calibration`` file (same schema).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.episode import CameraStream, Episode, Provenance, RobotDescription, RobotStream
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.geometry import matrix_from_pos_quat
from r2rdreamer.io.base import DatasetReader
from r2rdreamer.io.lerobot_frames import MaskColumnFrames, VideoFrames
from r2rdreamer.io.metadata import DatasetMeta, frames_size, load_structured_file

SIDECAR = "meta/r2rdreamer.json"
DEFAULT_DEPTH_MAX_M = 4.095  # 4095 12-bit codes -> exactly 1 mm per step
RGB_PREFIX, DEPTH_PREFIX, MASK_PREFIX = "observation.images.", "observation.depth.", "observation.masks."
STATE_KEY, EE_KEY, ACTION_KEY = "observation.state", "observation.ee_pose", "action"


def pose_key(cam: str) -> str:
    return f"observation.cameras.{cam}.T_world_cam"


def is_lerobot_dataset(path: Path) -> bool:
    return (path / "meta" / "info.json").is_file()


def quiet_lerobot() -> None:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
    for name in ("lerobot", "torchcodec"):
        logging.getLogger(name).setLevel(logging.ERROR)
    # datasets logs a damaged parquet file at ERROR level before raising; we report it ourselves.
    import datasets

    datasets.logging.set_verbosity(logging.CRITICAL)
    datasets.disable_progress_bars()  # our own progress bar reports episodes
    logging.getLogger("datasets").setLevel(logging.CRITICAL)


class LeRobotReader(DatasetReader):
    format_name = "lerobot"

    def __init__(self, path: Path, calibration: DatasetMeta | None = None) -> None:
        super().__init__(path)
        if not is_lerobot_dataset(self.path):
            raise InputError("not a LeRobot dataset (no meta/info.json)", str(self.path))
        check_info(self.path)
        quiet_lerobot()
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        try:
            self.ds = LeRobotDataset(f"local/{self.path.name}", root=self.path, video_backend="pyav",
                                     return_uint8=True, depth_output_unit="m")
            self.hf = self.ds.hf_dataset
        except damaged_dataset_errors() as err:
            broken = _first_unreadable_parquet(self.path)
            where = f"{self.path}: {broken.relative_to(self.path)}" if broken else str(self.path)
            raise InputError(f"cannot load LeRobot dataset ({_root_cause(err)})", where) from None
        if self.ds.meta.total_episodes == 0 or self.hf is None or len(self.hf) == 0:
            raise InputError("dataset has zero episodes", str(self.path))
        sidecar_path = self.path / SIDECAR
        sidecar = DatasetMeta()
        if sidecar_path.is_file():
            with input_context(sidecar_path):
                sidecar = DatasetMeta.from_dict(load_structured_file(sidecar_path), ("lerobot",))
        self.has_sidecar = sidecar_path.is_file()
        self.sidecar, self.calibration = sidecar, calibration
        self.meta = sidecar.merged(calibration)
        user_layout = (calibration.extra.get("lerobot") if calibration else None) or {}
        self.layout: dict[str, Any] = {**(sidecar.extra.get("lerobot") or {}), **user_layout}
        self.camera_keys = self._camera_keys()

    def __len__(self) -> int:
        return int(self.ds.meta.total_episodes)

    def extra_info(self) -> dict[str, str]:
        info = self.ds.meta.info
        return {"codebase_version": str(info.get("codebase_version")),
                "features": ", ".join(k for k in self.ds.meta.features if not k.startswith(("timestamp", "frame_", "episode_", "index", "task_"))),
                "sidecar": "yes" if self.has_sidecar else "no (calibration only from --calibration)"}

    def _camera_keys(self) -> dict[str, dict[str, str]]:
        """Camera name -> {rgb, depth, masks} feature keys, from the metadata or by naming convention."""
        features = self.ds.meta.features
        depth_keys = set(self.ds.meta.depth_keys)
        rgb_keys = [k for k in self.ds.meta.camera_keys if k not in depth_keys and k not in _mask_keys(features)]
        cams: dict[str, dict[str, str]] = {}
        for key in rgb_keys:
            name = key.rsplit(".", 1)[-1]
            entry = {"rgb": key}
            for d in depth_keys:
                if d.rsplit(".", 1)[-1].removesuffix("_depth") == name:
                    entry["depth"] = d
            if MASK_PREFIX + name in features:
                entry["masks"] = MASK_PREFIX + name
            cams[name] = entry
        for name, cal in self.meta.cameras.items():
            cams[name] = {**cams.get(name, {}), **cal.keys}
            if "rgb" not in cams[name]:
                raise InputError(f"no RGB feature {RGB_PREFIX + name!r} in the dataset; set rgb_key",
                                 f"cameras.{name}")
            for role, key in cams[name].items():
                if key not in features:
                    raise InputError(f"feature {key!r} not in the dataset", f"cameras.{name}.{role}_key")
        if not cams:
            raise InputError("dataset has no RGB camera feature", str(self.path))
        return cams

    def episode(self, index: int) -> Episode:
        with input_context(f"{self.path}: episode {index}"):
            ep_meta = self.ds.meta.episodes[index]
            lo, hi = int(ep_meta["dataset_from_index"]), int(ep_meta["dataset_to_index"])
            if hi <= lo:
                raise InputError("episode is empty (0 frames)")
            rows = self.hf.select(range(lo, hi)).with_format("numpy")
            columns = self._numeric_columns(rows)
            timestamps = np.asarray(columns["timestamp"], dtype=np.float64).reshape(-1)
            info = self._episode_info(index)
            meta = self._episode_meta(info)
            cameras = {name: self._camera(meta, name, keys, index, ep_meta, timestamps, rows, columns)
                       for name, keys in self.camera_keys.items()}
            robot = self._robot(columns, hi - lo)
            actions = np.asarray(columns[ACTION_KEY], dtype=np.float64) if ACTION_KEY in columns else np.zeros((hi - lo, 0))
            spec = meta.action_spec or ActionSpec(kind="unspecified", dim=max(1, actions.shape[1]))
            return Episode(
                episode_id=str(info.get("episode_id", f"episode_{index:06d}")),
                task=str((ep_meta.get("tasks") or [""])[0]),
                fps=float(self.ds.meta.fps),
                cameras=cameras,
                robot=robot,
                actions=actions,
                action_spec=spec,
                object_names=meta.object_names,
                provenance=Provenance.from_dict(info.get("provenance")),
            )

    def _numeric_columns(self, rows: Any) -> dict[str, np.ndarray]:
        """Non-image columns of ``rows`` as ``(n, *shape)`` arrays (images stay lazy)."""
        features = self.ds.meta.features
        keys = [k for k in rows.column_names if features.get(k, {}).get("dtype") not in ("image", "video")]
        table = rows.select_columns(keys)[:]
        n = len(rows)
        return {k: np.asarray(table[k]).reshape((n, *features[k]["shape"])) if k in features else np.asarray(table[k])
                for k in keys}

    def _episode_info(self, index: int) -> dict[str, Any]:
        episodes = self.layout.get("episodes") or []
        return episodes[index] if index < len(episodes) else {}

    def _episode_meta(self, info: dict[str, Any]) -> DatasetMeta:
        """Sidecar metadata, then this episode's own calibration/objects, then the user's file."""
        with input_context(SIDECAR):
            own = DatasetMeta.from_dict({k: info[k] for k in ("cameras", "objects") if k in info})
        return self.sidecar.merged(own).merged(self.calibration)

    def _camera(self, meta: DatasetMeta, name, keys, index, ep_meta, timestamps, rows, columns) -> CameraStream:
        cal = meta.cameras.get(name)
        T = cal.T_world_cam if cal else None
        if pose_key(name) in columns:
            T = np.asarray(columns[pose_key(name)], dtype=np.float64).reshape(-1, 4, 4)

        def video(key: str) -> VideoFrames:
            path = self.path / self.ds.meta.get_video_file_path(index, key)
            offset = float(ep_meta[f"videos/{key}/from_timestamp"])
            feature = self.ds.meta.features[key]
            return VideoFrames(path, timestamps + offset, tuple(feature["shape"]), key in self.ds.meta.depth_keys,
                               feature.get("info") or {}, self.ds.tolerance_s)

        rgb = video(keys["rgb"])
        with input_context(f"cameras.{name}"):
            return CameraStream(
                name=name,
                rgb=rgb,
                K=cal.for_stream(frames_size(rgb), f"cameras.{name}") if cal else None,
                T_world_cam=T,
                depth=video(keys["depth"]) if "depth" in keys else None,
                masks=MaskColumnFrames(rows, keys["masks"], tuple(self.ds.meta.features[keys["masks"]]["shape"][:2]))
                if "masks" in keys else None,
            )

    def _robot(self, columns: dict[str, Any], n: int) -> RobotStream:
        layout = self.layout
        desc = self.meta.robot or RobotDescription()
        state_key = layout.get("state_key", STATE_KEY)
        state = np.asarray(columns[state_key], dtype=np.float64) if state_key in columns else np.zeros((n, 0))
        gi = layout.get("gripper_index")
        joints = layout.get("joint_indices", [i for i in range(state.shape[1]) if i != gi])
        q = state[:, joints]
        grip = None
        if gi is not None:
            open_v, closed_v = layout.get("gripper_range", [0.0, 1.0])
            grip = np.clip((state[:, gi] - open_v) / (closed_v - open_v), 0.0, 1.0)
        ee_key = layout.get("ee_pose_key", EE_KEY)
        T_ee = None
        if ee_key in columns:
            ee = np.asarray(columns[ee_key], dtype=np.float64)
            T_ee = matrix_from_pos_quat(ee[:, :3], ee[:, 3:7])
        with input_context(state_key):
            return RobotStream(desc, q, T_ee, grip)


def _mask_keys(features: dict[str, Any]) -> set[str]:
    return {k for k in features if k.startswith(MASK_PREFIX)}


# what every reader of meta/info.json needs: field -> (accepted types, what to call them)
INFO_FIELDS: dict[str, tuple[tuple[type, ...], str]] = {
    "codebase_version": ((str,), "a string"), "fps": ((int, float), "a number"), "features": ((dict,), "an object"),
    "total_episodes": ((int,), "an integer"), "total_frames": ((int,), "an integer"), "data_path": ((str,), "a string")}


def check_info(root: Path) -> dict[str, Any]:
    """Parse ``root/meta/info.json`` and check the fields every reader needs, so that a damaged
    or hand-edited file is named with its field instead of surfacing as an error deep in lerobot."""
    where = f"{root}: meta/info.json"
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"cannot parse ({str(err).splitlines()[0]})", where) from None
    if not isinstance(info, dict):
        raise InputError("must contain a JSON object", where)
    for key, (types, kind) in INFO_FIELDS.items():
        if key not in info:
            raise InputError("missing required key", f"{where}: {key}")
        if isinstance(info[key], bool) or not isinstance(info[key], types):
            raise InputError(f"must be {kind}, got {info[key]!r}", f"{where}: {key}")
    if info["fps"] <= 0:
        raise InputError(f"must be positive, got {info['fps']!r}", f"{where}: fps")
    for name, feat in info["features"].items():
        if not isinstance(feat, dict) or not isinstance(feat.get("dtype"), str) or not isinstance(feat.get("shape"), list):
            raise InputError("must be an object with a 'dtype' string and a 'shape' list", f"{where}: features.{name}")
    return info


def damaged_dataset_errors() -> tuple[type[BaseException], ...]:
    """What loading a damaged LeRobot dataset raises inside lerobot, pyarrow and datasets
    (unreadable files, malformed JSON or parquet, missing columns); our own code does not run
    there, so these are input faults, not bugs."""
    import pyarrow as pa
    from datasets.exceptions import DatasetsError

    return OSError, ValueError, KeyError, IndexError, TypeError, pa.ArrowException, DatasetsError


def _first_unreadable_parquet(root: Path) -> Path | None:
    """The first parquet file under ``root`` whose footer cannot be read, if any."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for path in sorted(root.rglob("*.parquet")):
        try:
            pq.read_metadata(path)
        except (pa.ArrowException, OSError):  # what pyarrow raises for a damaged file
            return path
    return None


def _root_cause(err: BaseException) -> str:
    """``Type: first line`` of the innermost exception in ``err``'s cause chain."""
    while (err.__cause__ or err.__context__) is not None:
        err = err.__cause__ or err.__context__
    text = str(err).strip()
    return f"{type(err).__name__}: {text.splitlines()[0] if text else ''}"
