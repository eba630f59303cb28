"""Lazy frame sequences over a LeRobot dataset's videos and image columns.

Video frames are decoded in chunks with lerobot's own decoder (``decode_video_frames``) and
depth codes are turned into metres with lerobot's ``dequantize_depth``, so what we read is
exactly what a LeRobot training loader reads. At most one chunk per stream is held.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.core.frames import Frames
from r2rdreamer.io.base import captured_native_stderr

CHUNK = 16


class VideoFrames(Frames):
    """Frames of one episode inside a LeRobot video file.

    Args:
        path: the mp4 file.
        timestamps: ``(T,)`` seconds of each frame inside that file.
        feature_shape: the feature's ``(H, W, C)``.
        is_depth: depth-map video (returns float32 metres ``(H, W)``) or RGB (uint8 ``(H, W, 3)``).
        info: the feature's ``info`` block (depth quantisation parameters).
    """

    def __init__(self, path: Path, timestamps: np.ndarray, feature_shape: tuple[int, ...], is_depth: bool,
                 info: dict[str, Any], tolerance_s: float) -> None:
        self.path = Path(path)
        self.timestamps = np.asarray(timestamps, dtype=np.float64)
        self.is_depth = is_depth
        self.info = info
        self.tolerance_s = tolerance_s
        h, w = int(feature_shape[0]), int(feature_shape[1])
        self.frame_shape = (h, w) if is_depth else (h, w, 3)
        self.dtype = np.dtype(np.float32 if is_depth else np.uint8)
        self._chunk_start = -1
        self._chunk: np.ndarray | None = None
        if not self.path.is_file():
            raise InputError("video file not found", str(self.path))

    def __len__(self) -> int:
        return len(self.timestamps)

    def _load(self, index: int) -> np.ndarray:
        if self._chunk is None or not self._chunk_start <= index < self._chunk_start + len(self._chunk):
            start = index - index % CHUNK
            self._chunk = self._decode(start, min(start + CHUNK, len(self)))
            self._chunk_start = start
        return self._chunk[index - self._chunk_start]

    def _decode(self, start: int, stop: int) -> np.ndarray:
        from lerobot.datasets.depth_utils import dequantize_depth
        from lerobot.datasets.video_utils import decode_video_frames

        ts = self.timestamps[start:stop].tolist()
        try:
            with captured_native_stderr(replay_on_error=False):
                frames = decode_video_frames(self.path, ts, self.tolerance_s, "pyav", return_uint8=True,
                                             is_depth=self.is_depth)
        except damaged_video_errors() as err:
            text = str(err).strip().splitlines()
            raise InputError(f"cannot decode frames {start}..{stop - 1} ({type(err).__name__}: "
                             f"{text[0] if text else ''}); file truncated or corrupt?", str(self.path)) from None
        if self.is_depth:
            metres = dequantize_depth(
                frames, depth_min=self.info.get("video.depth_min", 0.01), depth_max=self.info.get("video.depth_max", 10.0),
                shift=self.info.get("video.shift", 3.5), use_log=self.info.get("video.use_log", True), output_unit="m",
            )
            return np.asarray(metres, dtype=np.float32)[:, 0]
        return np.ascontiguousarray(np.asarray(frames).transpose(0, 2, 3, 1))


class MaskColumnFrames(Frames):
    """uint16 label images stored as an image column of the episode's parquet rows."""

    def __init__(self, rows: Any, key: str, shape: tuple[int, int]) -> None:
        self.rows = rows
        self.key = key
        self.frame_shape = (int(shape[0]), int(shape[1]))
        self.dtype = np.dtype(np.uint16)

    def __len__(self) -> int:
        return len(self.rows)

    def _load(self, index: int) -> np.ndarray:
        value = np.asarray(self.rows[index][self.key])
        return np.rint(value).astype(np.uint16).reshape(self.frame_shape)


def damaged_video_errors() -> tuple[type[BaseException], ...]:
    """What decoding a damaged or truncated video raises (PyAV's errors, a missing or short
    file, lerobot's timestamp check); anything else is a bug and is not turned into exit 2."""
    import av
    from lerobot.datasets.video_utils import FrameTimestampError

    return av.error.FFmpegError, FrameTimestampError, EOFError, OSError, ValueError, IndexError, RuntimeError
