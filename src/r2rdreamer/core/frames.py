"""Lazy frame sequences.

An episode's images are never required to sit in memory: every image stream is a
``Frames`` object, a read-only sequence that loads frame ``t`` on access (from a PNG,
an HDF5 dataset, a video file...). ``ArrayFrames`` wraps in-memory arrays.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from r2rdreamer.core.errors import InputError


class Frames(ABC):
    """A read-only, lazily loaded sequence of equally shaped images.

    Attributes:
        frame_shape: shape of one frame, e.g. ``(H, W, 3)``.
        dtype: numpy dtype of one frame.
    """

    frame_shape: tuple[int, ...]
    dtype: np.dtype

    @abstractmethod
    def __len__(self) -> int: ...

    @abstractmethod
    def _load(self, index: int) -> np.ndarray:
        """Load frame ``index`` (already bounds-checked, non-negative)."""

    def __getitem__(self, index: int) -> np.ndarray:
        n = len(self)
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"frame index must be an int, got {type(index).__name__}")
        index = int(index)
        if index < 0:
            index += n
        if not 0 <= index < n:
            raise IndexError(f"frame {index} out of range for {n} frames")
        return self._load(index)

    def __iter__(self) -> Iterator[np.ndarray]:
        for t in range(len(self)):
            yield self[t]


class ArrayFrames(Frames):
    """Frames held in memory: a ``(T, *frame_shape)`` array or a list of equal arrays."""

    def __init__(self, frames: np.ndarray | Sequence[np.ndarray]) -> None:
        if isinstance(frames, np.ndarray):
            if frames.ndim < 3:
                raise InputError(f"expected (T, H, W[, C]) frames, got shape {frames.shape}")
            self._frames: np.ndarray | Sequence[np.ndarray] = frames
            self.frame_shape = tuple(frames.shape[1:])
            self.dtype = frames.dtype
        else:
            frames = list(frames)
            if not frames:
                raise InputError("no frames")
            shapes = {f.shape for f in frames}
            dtypes = {f.dtype for f in frames}
            if len(shapes) != 1 or len(dtypes) != 1:
                raise InputError(f"frames differ in shape or dtype: {sorted(map(str, shapes | dtypes))}")
            self._frames = frames
            self.frame_shape = tuple(frames[0].shape)
            self.dtype = frames[0].dtype

    def __len__(self) -> int:
        return len(self._frames)

    def _load(self, index: int) -> np.ndarray:
        return self._frames[index]


class LoaderFrames(Frames):
    """Frames produced by calling ``load(index)``; shape and dtype are given up front."""

    def __init__(
        self,
        length: int,
        load: Callable[[int], np.ndarray],
        frame_shape: tuple[int, ...],
        dtype: np.dtype | type,
    ) -> None:
        self._length = int(length)
        self._loader = load
        self.frame_shape = tuple(frame_shape)
        self.dtype = np.dtype(dtype)

    def __len__(self) -> int:
        return self._length

    def _load(self, index: int) -> np.ndarray:
        return self._loader(index)


class DepthFrames(Frames):
    """Wraps a depth stream so every frame is float32 metres with invalid pixels set to 0.

    Non-finite and negative values are invalid pixels, not errors. A frame with no valid
    pixel at all raises ``InputError`` naming the stream and frame.
    """

    def __init__(self, inner: Frames, name: str = "depth") -> None:
        if len(inner.frame_shape) == 3 and inner.frame_shape[2] == 1:
            self.frame_shape = inner.frame_shape[:2]
        elif len(inner.frame_shape) == 2:
            self.frame_shape = inner.frame_shape
        else:
            raise InputError(f"depth frames must be (H, W) or (H, W, 1), got {inner.frame_shape}", name)
        if not np.issubdtype(inner.dtype, np.floating):
            raise InputError(
                f"depth must be floating-point metres, got dtype {inner.dtype} "
                "(convert millimetre integers with depth_mm * 0.001)",
                name,
            )
        self.inner = inner
        self.name = name
        self.dtype = np.dtype(np.float32)

    def __len__(self) -> int:
        return len(self.inner)

    def _load(self, index: int) -> np.ndarray:
        depth = sanitize_depth(self.inner[index])
        if not depth.any():
            raise InputError(f"depth frame {index} has no valid pixel (all zero, negative or non-finite)", self.name)
        return depth


def sanitize_depth(depth: np.ndarray) -> np.ndarray:
    """Return ``depth (H, W[, 1])`` as float32 ``(H, W)`` metres with invalid pixels set to 0."""
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim == 3:
        depth = depth[..., 0]
    invalid = ~np.isfinite(depth) | (depth < 0)
    if invalid.any():
        depth = np.where(invalid, np.float32(0.0), depth)
    return depth
