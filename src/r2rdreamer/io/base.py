"""Reader interface and crash-safe output helpers shared by all dataset formats."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError


class DatasetReader(ABC):
    """A dataset on disk, read one episode at a time (episodes stream their frames lazily)."""

    format_name: str = ""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    @abstractmethod
    def __len__(self) -> int:
        """Number of episodes."""

    @abstractmethod
    def episode(self, index: int) -> Episode:
        """Episode ``index`` (0-based)."""

    def __iter__(self) -> Iterator[Episode]:
        for i in range(len(self)):
            yield self.episode(i)

    def extra_info(self) -> dict[str, str]:
        """Format-specific lines for ``inspect`` (e.g. feature keys)."""
        return {}


def check_output_path(dst: Path, overwrite: bool) -> None:
    """Refuse to write over an existing path unless ``overwrite``."""
    if dst.exists() and not overwrite:
        raise InputError("output already exists (pass --overwrite to replace it)", str(dst))
    if dst.parent.exists() and not dst.parent.is_dir():
        raise InputError("parent is not a directory", str(dst.parent))


@contextmanager
def atomic_output(dst: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary sibling path; on success it replaces ``dst`` in one rename.

    On any exception the temporary output is removed and ``dst`` is left as it was, so a
    failed or interrupted write never leaves a half-written dataset at the destination.
    """
    dst = Path(dst)
    check_output_path(dst, overwrite)
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"cannot be created ({err.strerror or err})", str(dst.parent)) from None
    tmp = dst.with_name(f".{dst.name}.partial-{os.getpid()}")
    _remove(tmp)
    try:
        yield tmp
        if not tmp.exists():
            raise RuntimeError(f"writer produced nothing at {tmp}")
        if dst.exists():
            old = dst.with_name(f".{dst.name}.old-{os.getpid()}")
            os.replace(dst, old)
            os.replace(tmp, dst)
            _remove(old)
        else:
            os.replace(tmp, dst)
    except BaseException:
        _remove(tmp)
        raise


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


@contextmanager
def captured_native_stderr(replay_on_error: bool = True) -> Iterator[None]:
    """Hold back what native code (x265, SVT-AV1, FFmpeg) writes to file descriptor 2.

    Encoders and decoders print banners and warnings straight to the process's stderr; the
    CLI's contract is one line per error, so the text is dropped on success and, when
    ``replay_on_error``, replayed if the block raises anything but an ``InputError`` (whose
    message already says what broke; callers that turn a native failure into one pass False).
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as buf:
        os.dup2(buf.fileno(), 2)
        failed = False
        try:
            yield
        except InputError:
            raise
        except BaseException:
            failed = True
            raise
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if failed and replay_on_error:
                buf.seek(0)
                sys.stderr.write(buf.read()[-4000:].decode(errors="replace"))
