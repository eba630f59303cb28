"""Small files written whole: a reader sees the old text or the new, never a truncated file."""

from __future__ import annotations

import os
from pathlib import Path


def write_text_whole(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` as one rename of a temporary sibling (``.NAME.partial-PID``).

    A process killed while writing leaves the old file; a concurrent reader (another run with
    the same output folder) never sees it empty; two writers never share a temporary."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
