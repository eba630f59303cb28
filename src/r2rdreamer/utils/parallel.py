"""Worker processes that do not oversubscribe the machine: each runs its numerical libraries
(OpenMP / BLAS, numba, OpenCV, torch) on one thread, so W workers use W cores."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextmanager
def one_thread_per_worker() -> Iterator[None]:
    """While open, processes spawned from here start with one thread per library (the
    variables are read at import time, so they must be in the environment they inherit)."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update({k: "1" for k in THREAD_VARIABLES})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def single_threaded() -> None:
    """In a worker: one thread for the libraries already imported, and their warnings kept off
    stderr as in the main process."""
    import sys

    import cv2

    from r2rdreamer.utils.library_warnings import quiet_library_warnings

    quiet_library_warnings()

    cv2.setNumThreads(1)
    if "torch" in sys.modules:  # lerobot imports it; do not import it just for this
        sys.modules["torch"].set_num_threads(1)
