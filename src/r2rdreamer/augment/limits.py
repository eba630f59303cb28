"""What ``augment`` refuses before it writes anything, because it could not be honoured: a run
directory inside its own source or where nothing can be written, an output size beyond any
camera, and a run whose frame buffers or dataset would not fit on the disk.

The estimates are deliberately rough and on the generous side of what a run needs (they only
have to tell an absurd request from a large one): the frame buffers hold one episode's frames
per worker uncompressed, and the dataset takes about ``DATASET_BYTES_PER_PIXEL`` per pixel
of every frame (AV1 at lerobot's default quality measured 0.05, ``benchmarks/output_quality.py``)
plus ``TABLE_BYTES_PER_FRAME``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from r2rdreamer.core.errors import InputError

MAX_SIDE = 8192  # pixels: more than any camera a policy is trained on
DATASET_BYTES_PER_PIXEL = 0.1
TABLE_BYTES_PER_FRAME = 400
GB = 1024 ** 3


def existing_ancestor(path: Path) -> Path:
    """The nearest folder at or above ``path`` that exists."""
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_out_path(out: Path, src: Path, field: str = "--out") -> None:
    """Refuse an output (run directory or dataset) inside, equal to or around the source
    dataset (an ``--overwrite`` would delete the source), or one that cannot be created.
    ``field`` names the argument in the message."""
    out_abs, src_abs = Path(out).resolve(), Path(src).resolve()
    if out_abs == src_abs or src_abs in out_abs.parents:
        raise InputError(f"is inside the source dataset {src}; write the output elsewhere", field)
    if out_abs in src_abs.parents:
        raise InputError(f"contains the source dataset {src}; write the output elsewhere", field)
    if out_abs.exists() and not out_abs.is_dir():  # an existing file: replacing it is the command's rule
        return
    base = existing_ancestor(out_abs)
    if not base.is_dir():
        raise InputError(f"cannot be created: {base} is not a directory", field)
    try:  # permissions alone do not say it (root, read-only mounts, /proc): try, and leave nothing
        os.rmdir(tempfile.mkdtemp(prefix=".r2rdreamer-probe-", dir=base))
    except OSError as err:
        raise InputError(f"cannot be created: {base} cannot be written ({err.strerror or err})", field) from None


def check_size(size: tuple[int, int] | None, where: str = "output.size") -> None:
    if size is not None and max(size) > MAX_SIDE:
        raise InputError(f"{size[0]}x{size[1]} is beyond any camera (at most {MAX_SIDE} pixels a side)", where)


def max_workers() -> int:
    """The most local worker processes a run may ask for: four per CPU core (each holds one
    episode's buffers; more only adds memory and start-up time)."""
    return 4 * (os.cpu_count() or 1)


def check_disk(out: Path, frames: int, size: tuple[int, int], demos: int, workers: int, save_control: bool,
               field: str = "--num / --size") -> None:
    """Refuse a run whose buffers (``workers`` episodes of ``frames`` frames at ``size``) and
    dataset (``demos`` episodes) would not fit in the free space where ``out`` goes; ``field``
    names the arguments that set the count and size."""
    w, h = size
    channels = 3 + (3 + 2 if save_control else 0)  # RGB, plus the control RGB and the uint16 hole mask
    buffers = workers * frames * w * h * channels
    dataset = demos * frames * (w * h * DATASET_BYTES_PER_PIXEL * (2 if save_control else 1) + TABLE_BYTES_PER_FRAME)
    need = buffers + dataset
    base = existing_ancestor(out)
    free = shutil.disk_usage(base).free
    if need > free:
        raise InputError(f"needs about {need / GB:.1f} GB ({demos} demos of {frames} frames at {w}x{h}, "
                         f"{workers} worker buffers) but {base} has {free / GB:.1f} GB free; ask for fewer or "
                         "smaller demos", field)
