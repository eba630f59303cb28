"""Disk-backed frame buffers: a producer (the simulator's renderer, the augment pipeline) writes
frames in time order, dataset writers read them lazily.

Frames go to ``.npy`` memory maps in a temporary folder, so a long episode costs disk, not
memory; the folder is removed when the store is closed.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from r2rdreamer.core.frames import Frames, LoaderFrames

KINDS = {"rgb": (np.uint8, (3,)), "depth": (np.float32, ()), "masks": (np.uint16, ())}


class FrameStore:
    """``num_frames`` frames of each camera and kind (rgb, depth, masks) at ``(width, height)``,
    in a new folder under ``root`` (default: the system's temporary folder). ``kinds``: the
    kinds every camera has, or ``{camera: kinds}``."""

    def __init__(self, cameras: list[str], num_frames: int, size: tuple[int, int],
                 kinds: tuple[str, ...] | dict[str, tuple[str, ...]] = ("rgb", "depth", "masks"),
                 root: Path | None = None) -> None:
        if root is not None:
            Path(root).mkdir(parents=True, exist_ok=True)
        self.dir = Path(tempfile.mkdtemp(prefix="r2rdreamer-frames-", dir=root))
        w, h = size
        self.arrays: dict[tuple[str, str], np.ndarray] = {}
        for cam in cameras:
            for kind in kinds[cam] if isinstance(kinds, dict) else kinds:
                dtype, tail = KINDS[kind]
                path = self.dir / f"{cam}_{kind}.npy"
                self.arrays[cam, kind] = np.lib.format.open_memmap(path, "w+", dtype, (num_frames, h, w) + tail)

    def put(self, t: int, cam: str, kind: str, frame: np.ndarray) -> None:
        self.arrays[cam, kind][t] = frame

    def frames(self, cam: str, kind: str, length: int | None = None) -> Frames:
        arr = self.arrays[cam, kind]
        n = len(arr) if length is None else length
        return LoaderFrames(n, lambda t: np.array(arr[t]), arr.shape[1:], arr.dtype)

    def close(self) -> None:
        self.arrays.clear()
        shutil.rmtree(self.dir, ignore_errors=True)
