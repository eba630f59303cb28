"""The one way the package writes a video for people to watch (previews, rollouts, training
pairs, segmentation overlays): H.264 in MP4 with ``yuv420p`` pixels, which browsers and
notebooks play, through PyAV. Written to a hidden sibling and renamed when closed, so a reader
never sees half a file; frames are encoded as they arrive (nothing is held)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path
from types import TracebackType

import numpy as np

CRF = 20  # x264 quality: visually lossless for previews at a few hundred kB per clip


@contextmanager
def _quiet_libav() -> Iterator[None]:
    """Keep x264's banner and statistics (libav INFO messages) off stderr; errors still show."""
    import av.logging

    before = av.logging.get_level()
    av.logging.set_level(av.logging.ERROR)
    try:
        yield
    finally:
        av.logging.set_level(before)


class VideoWriter:
    """``with VideoWriter(path, fps) as w: w.write(rgb)`` for ``uint8 (H, W, 3)`` RGB frames of
    one size. Odd sizes are padded by one edge pixel (``yuv420p`` needs even sizes)."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path = Path(path)
        self.tmp = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix or '.mp4'}")
        self.fps = Fraction(float(fps)).limit_denominator(1001)
        self._container = None
        self._stream = None
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def _open(self, h: int, w: int) -> None:
        import av

        self.path.parent.mkdir(parents=True, exist_ok=True)
        with _quiet_libav():
            self._container = av.open(str(self.tmp), "w", format="mp4")
            stream = self._container.add_stream("libx264", rate=self.fps)
            stream.width, stream.height = w + w % 2, h + h % 2
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(CRF), "preset": "veryfast"}
        self._stream, self._size = stream, (h, w)

    def write(self, rgb: np.ndarray) -> None:
        import av

        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected uint8 (H, W, 3) RGB, got {rgb.dtype} {rgb.shape}")
        if self._container is None:
            self._open(*rgb.shape[:2])
        if rgb.shape[:2] != self._size:
            raise ValueError(f"frame {self.frames} is {rgb.shape[:2]}, the video is {self._size}")
        h, w = rgb.shape[:2]
        if h % 2 or w % 2:
            rgb = np.pad(rgb, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        with _quiet_libav():
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        """Flush and rename into place (nothing is written for a video without frames)."""
        if self._container is None:
            return
        with _quiet_libav():
            for packet in self._stream.encode():
                self._container.mux(packet)
            self._container.close()
        self._container = None
        self.tmp.replace(self.path)

    def abort(self) -> None:
        if self._container is not None:
            self._container.close()
            self._container = None
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None) -> None:
        self.close() if kind is None else self.abort()


def write_video(path: Path, frames: Iterable[np.ndarray], fps: float) -> int:
    """Write RGB frames to ``path`` (see ``VideoWriter``); returns the number of frames."""
    with VideoWriter(path, fps) as writer:
        for rgb in frames:
            writer.write(rgb)
    return writer.frames
