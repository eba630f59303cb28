"""Dataset readers and writers: LeRobot v3 (via ``lerobot``), robomimic-style HDF5, plain folders.

``open_dataset`` detects the format from the path; ``write_dataset`` writes crash-safely
(to a temporary sibling, renamed into place at the end).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.io.base import DatasetReader
from r2rdreamer.io.folder import FolderReader, is_folder_dataset, write_folder
from r2rdreamer.io.lerobot import LeRobotReader, is_lerobot_dataset
from r2rdreamer.io.lerobot_writer import write_lerobot
from r2rdreamer.io.metadata import DatasetMeta, load_calibration
from r2rdreamer.io.robomimic import HDF5_SUFFIXES, RobomimicReader, is_hdf5_dataset, write_robomimic

FORMATS = ("lerobot", "hdf5", "folder")
OUTPUT_FORMATS = FORMATS + ("lerobot-v2.1",)  # v2.1 is written (for openpi / GR00T), not read
_READERS = {"lerobot": LeRobotReader, "hdf5": RobomimicReader, "folder": FolderReader}

__all__ = ["FORMATS", "OUTPUT_FORMATS", "DatasetMeta", "DatasetReader", "detect_format", "load_calibration", "open_dataset",
           "open_source", "output_format", "write_dataset"]


def detect_format(path: Path) -> str:
    """Name the format of an existing dataset at ``path``."""
    path = Path(path)
    if not path.exists():
        raise InputError("no such file or directory", str(path))
    if path.is_dir():
        if is_lerobot_dataset(path):
            return "lerobot"
        if is_folder_dataset(path):
            return "folder"
        if (path / "meta").is_dir() or (path / "data").is_dir():
            raise InputError("looks like a LeRobot dataset but meta/info.json is missing", str(path))
        raise InputError("directory is neither a LeRobot dataset (meta/info.json) nor a folder dataset "
                         "(episode.json); pass --format", str(path))
    if is_hdf5_dataset(path):
        return "hdf5"
    raise InputError("file is not an HDF5 dataset (is it truncated or corrupt?)", str(path))


def output_format(path: Path, requested: str | None) -> str:
    """Format to write at ``path``: the requested one, else ``hdf5`` for ``*.hdf5``/``*.h5``, else ``lerobot``."""
    if requested:
        if requested not in OUTPUT_FORMATS:
            raise InputError(f"unknown format {requested!r}; expected one of {OUTPUT_FORMATS}", "--format")
        return requested
    return "hdf5" if Path(path).suffix.lower() in HDF5_SUFFIXES else "lerobot"


def open_dataset(path: Path, format: str | None = None, calibration: DatasetMeta | None = None) -> DatasetReader:
    """Open the dataset at ``path`` (format detected unless given); ``calibration`` overrides its metadata."""
    path = Path(path)
    if format is not None and format not in FORMATS:
        raise InputError(f"unknown format {format!r}; expected one of {FORMATS}", "--format")
    if not path.exists():
        raise InputError("no such file or directory", str(path))
    return _READERS[format or detect_format(path)](path, calibration)


def write_dataset(episodes: Iterable[Episode], path: Path, format: str, overwrite: bool = False) -> int:
    """Write ``episodes`` at ``path`` in ``format``; returns the number written."""
    if format == "lerobot":
        return write_lerobot(episodes, path, overwrite)
    if format == "hdf5":
        return write_robomimic(episodes, path, overwrite)
    if format == "folder":
        return write_folder(episodes, path, overwrite)
    if format == "lerobot-v2.1":
        from r2rdreamer.io.lerobot_v21 import write_lerobot_v21

        return write_lerobot_v21(episodes, path, overwrite)
    raise InputError(f"unknown format {format!r}; expected one of {OUTPUT_FORMATS}", "--format")


def open_source(path: Path, format: str | None = None, calibration: Path | str | None = None) -> DatasetReader:
    """``open_dataset`` with the calibration given as a file (``--calibration``), as every
    command and the augment pipeline open a source."""
    return open_dataset(path, format, load_calibration(Path(calibration)) if calibration else None)
