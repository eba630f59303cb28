"""Writing LeRobot v3.0 datasets through ``lerobot`` (feature layout: see ``r2rdreamer.io.lerobot``)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from r2rdreamer.core.episode import CameraStream, Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry import pos_quat_from_matrix
from r2rdreamer.io.base import atomic_output, captured_native_stderr
from r2rdreamer.io.lerobot import (
    ACTION_KEY,
    DEFAULT_DEPTH_MAX_M,
    DEPTH_PREFIX,
    EE_KEY,
    MASK_PREFIX,
    RGB_PREFIX,
    SIDECAR,
    STATE_KEY,
    pose_key,
    quiet_lerobot,
)
from r2rdreamer.io.metadata import CameraCalibration, DatasetMeta, camera_calibration
from r2rdreamer.utils.scheduling import ordinary_scheduling


def write_lerobot(episodes: Iterable[Episode], dst: Path, overwrite: bool = False, repo_id: str | None = None,
                  depth_max: float = DEFAULT_DEPTH_MAX_M, parallel_encoding: bool = True,
                  rgb_crf: float | None = None) -> int:
    """Write episodes with ``LeRobotDataset.create / add_frame / save_episode / finalize``.

    Depth beyond ``depth_max`` metres is stored as invalid (0), never clipped to a wrong value.
    ``rgb_crf``: the RGB videos' quality (AV1 CRF, lower is better and larger; None: lerobot's
    default, 30); depth stays lossless.
    ``parallel_encoding`` lets lerobot encode an episode's videos in one process each; a
    caller that already runs one writer per core passes False (each of those processes is a
    fresh interpreter). Returns the number of episodes written.
    """
    dst = Path(dst)
    with atomic_output(dst, overwrite) as tmp:
        sink = LeRobotSink(tmp, repo_id or f"local/{dst.name}", depth_max, parallel_encoding, rgb_crf)
        try:
            for ep in episodes:
                sink.add(ep)
            if not sink.episode_infos:
                raise InputError("no episodes to write", str(dst))
        except BaseException:
            sink.abort()
            raise
        sink.close()
    return len(sink.episode_infos)


class LeRobotSink:
    """Appends whole episodes to a new LeRobot dataset at ``root``; ``close`` finalises it."""

    def __init__(self, root: Path, repo_id: str, depth_max: float = DEFAULT_DEPTH_MAX_M,
                 parallel_encoding: bool = True, rgb_crf: float | None = None) -> None:
        quiet_lerobot()
        self.root, self.repo_id, self.depth_max, self.rgb_crf = Path(root), repo_id, depth_max, rgb_crf
        self.parallel_encoding = parallel_encoding
        self.ds: Any = None
        self.first: Episode | None = None
        self.episode_infos: list[dict[str, Any]] = []

    def _create(self, ep: Episode) -> None:
        from lerobot.configs.video import DepthEncoderConfig, RGBEncoderConfig
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        depth_encoder = DepthEncoderConfig(depth_min=0.0, depth_max=self.depth_max, use_log=False,
                                           extra_options={"x265-params": "lossless=1:log-level=error"})
        self.ds = LeRobotDataset.create(
            self.repo_id, fps=_int_fps(ep.fps), features=_features(ep), root=self.root, use_videos=True,
            video_backend="pyav", robot_type=ep.robot.description.name,
            depth_encoder=depth_encoder,
            rgb_encoder=None if self.rgb_crf is None else RGBEncoderConfig(crf=self.rgb_crf),  # None: lerobot's own
        )
        self.first = ep

    def add(self, ep: Episode) -> None:
        """Encode and save one whole episode (its frames are read one at a time)."""
        if self.ds is None:
            self._create(ep)
        _check_compatible(self.first, ep)
        # the streaming encoders run while frames are added (and may raise their threads to real time)
        with captured_native_stderr(), ordinary_scheduling():
            try:
                for frame in _frames(ep, self.depth_max):
                    self.ds.add_frame(frame)
            except BaseException:
                self.ds.clear_episode_buffer()  # stop the encoder threads of the unfinished episode
                raise
            self.ds.save_episode(parallel_encoding=self.parallel_encoding)
        self.episode_infos.append({"episode_id": ep.episode_id, "provenance": ep.provenance.to_dict(),
                                   "cameras": {n: _sidecar_calibration(c).to_dict() for n, c in ep.cameras.items()},
                                   "objects": {str(k): v for k, v in ep.object_names.items()}})

    def abort(self) -> None:
        """Stop lerobot's writer so nothing writes into ``root`` after the caller removes it."""
        if self.ds is not None:
            with captured_native_stderr(replay_on_error=False), ordinary_scheduling():
                try:
                    self.ds.finalize()
                except Exception:  # the dataset is being discarded; its own errors do not matter
                    pass

    def close(self) -> None:
        """Finalise the dataset and write the sidecar."""
        assert self.ds is not None and self.first is not None
        with captured_native_stderr(), ordinary_scheduling():
            self.ds.finalize()
        first = self.first
        n_joints = first.robot.joint_positions.shape[1]
        layout = {"state_key": STATE_KEY, "joint_indices": list(range(n_joints)),
                  "gripper_index": n_joints if first.robot.gripper is not None else None,
                  "ee_pose_key": EE_KEY, "episodes": self.episode_infos}
        meta = DatasetMeta(
            cameras={n: _sidecar_calibration(c) for n, c in first.cameras.items()},
            robot=first.robot.description, action_spec=first.action_spec, object_names=first.object_names,
            extra={"lerobot": layout},
        )
        (self.root / SIDECAR).write_text(json.dumps({"format_version": 1, **meta.to_dict()}, indent=1))


def _sidecar_calibration(cam: CameraStream) -> CameraCalibration:
    """``K`` and, for a static camera, its pose; moving cameras store poses per frame instead."""
    cal = camera_calibration(cam)
    return CameraCalibration(cal.K, cal.T_world_cam if cam.is_static else None, size=cal.size)


def _int_fps(fps: float) -> int:
    if abs(fps - round(fps)) > 1e-6:
        raise InputError(f"LeRobot datasets need an integer fps, got {fps}", "fps")
    return int(round(fps))


def _features(ep: Episode) -> dict[str, dict[str, Any]]:
    hwc = ["height", "width", "channels"]
    feats: dict[str, dict[str, Any]] = {}
    for name, cam in ep.cameras.items():
        w, h = cam.image_size
        feats[RGB_PREFIX + name] = {"dtype": "video", "shape": (h, w, 3), "names": hwc}
        if cam.depth is not None:
            feats[DEPTH_PREFIX + name] = {"dtype": "video", "shape": (h, w, 1), "names": hwc, "info": {"is_depth_map": True}}
        if cam.masks is not None:
            feats[MASK_PREFIX + name] = {"dtype": "image", "shape": (h, w, 1), "names": hwc}
        if not cam.is_static:
            feats[pose_key(name)] = {"dtype": "float32", "shape": (16,), "names": None}
    joint_names = list(ep.robot.description.joint_names) or [f"joint_{i}" for i in range(ep.robot.joint_positions.shape[1])]
    state_names = joint_names + (["gripper"] if ep.robot.gripper is not None else [])
    feats[STATE_KEY] = {"dtype": "float32", "shape": (len(state_names),), "names": state_names}
    if ep.robot.T_world_ee is not None:
        feats[EE_KEY] = {"dtype": "float32", "shape": (7,), "names": ["x", "y", "z", "qx", "qy", "qz", "qw"]}
    feats[ACTION_KEY] = {"dtype": "float32", "shape": (ep.action_spec.size,), "names": list(ep.action_spec.names)}
    return feats


def _check_compatible(first: Episode, ep: Episode) -> None:
    if _features(first) != _features(ep) or first.fps != ep.fps:
        raise InputError("episode has different cameras, image sizes, state or action layout than the first "
                         "episode; one LeRobot dataset needs one layout", f"episode {ep.episode_id}")


def _frames(ep: Episode, depth_max: float) -> Iterable[dict[str, Any]]:
    pos_quat = None
    if ep.robot.T_world_ee is not None:
        pos, quat = pos_quat_from_matrix(ep.robot.T_world_ee)
        pos_quat = np.concatenate([pos, quat], axis=1).astype(np.float32)
    state = ep.robot.joint_positions
    if ep.robot.gripper is not None:
        state = np.concatenate([state, ep.robot.gripper[:, None]], axis=1)
    state = state.astype(np.float32)
    actions = ep.actions.astype(np.float32)
    for t in range(ep.num_frames):
        frame: dict[str, Any] = {"task": ep.task, STATE_KEY: state[t], ACTION_KEY: actions[t]}
        if pos_quat is not None:
            frame[EE_KEY] = pos_quat[t]
        for name, cam in ep.cameras.items():
            frame[RGB_PREFIX + name] = np.ascontiguousarray(cam.rgb[t])
            if cam.depth is not None:
                d = cam.depth[t]
                frame[DEPTH_PREFIX + name] = np.where(d <= depth_max, d, 0.0).astype(np.float32)[..., None]
            if cam.masks is not None:
                frame[MASK_PREFIX + name] = cam.mask(t)[..., None]
            if not cam.is_static:
                frame[pose_key(name)] = cam.T_world_cam[t].reshape(16).astype(np.float32)
        yield frame
