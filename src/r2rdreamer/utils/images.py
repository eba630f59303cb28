"""Image files read and written through Python's own file handling (bytes in memory, decoded or
encoded by OpenCV): OpenCV's path-taking ``imread`` / ``imwrite`` cannot take every path (one
that is not valid UTF-8 crashed its reader), Python's ``open`` can."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def read_image(path: Path, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray | None:
    """The decoded image (OpenCV's channel order), or None when the file is missing or cannot
    be decoded."""
    try:
        data = np.fromfile(Path(path), dtype=np.uint8)
    except OSError:
        return None
    return cv2.imdecode(data, flags) if data.size else None


def write_image(path: Path, image: np.ndarray) -> bool:
    """Encode ``image`` by ``path``'s suffix and write it; False when it cannot be encoded."""
    ok, buf = cv2.imencode(Path(path).suffix or ".png", image)
    if not ok:
        return False
    buf.tofile(Path(path))
    return True
