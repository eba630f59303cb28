"""A disk cache of the task objects lifted per source frame.

Every augmented episode of a source re-projects the same source frames, so each frame's
objects are lifted once (decode, robot mask, unproject) and read back from disk afterwards:
the cost of an augmented episode no longer includes decoding the source video, and memory
still holds one frame at a time. Entries are written whole (temporary file + rename).
"""

from __future__ import annotations

import pickle
import shutil
import tempfile
from pathlib import Path

from r2rdreamer.scene.lift import PointSet


class ObjectCache:
    """Lifted objects by frame, in a new folder under ``root`` (default: the system's
    temporary folder), removed by ``close``."""

    def __init__(self, root: Path | None = None) -> None:
        if root is not None:
            Path(root).mkdir(parents=True, exist_ok=True)
        self.dir = Path(tempfile.mkdtemp(prefix="r2rdreamer-objects-", dir=root))

    def _path(self, t: int) -> Path:
        return self.dir / f"{t:06d}.pkl"

    def get(self, t: int) -> dict[int, PointSet] | None:
        """The objects of frame ``t`` (id -> points), or None when not cached."""
        path = self._path(t)
        if not path.is_file():
            return None
        with path.open("rb") as f:
            return {k: PointSet(*arrays) for k, arrays in pickle.load(f).items()}

    def put(self, t: int, objects: dict[int, PointSet]) -> None:
        tmp = self.dir / f".{t:06d}.partial"
        with tmp.open("wb") as f:  # the process's own scratch file: pickle is its fastest round trip
            pickle.dump({k: (s.points, s.colors, s.pixels) for k, s in objects.items()}, f, protocol=5)
        tmp.replace(self._path(t))

    def close(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)
