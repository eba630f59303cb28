"""Shared fixtures: small sample episodes and one written dataset per format."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

from _helpers import make_episode  # noqa: E402

from r2rdreamer.episode import Episode  # noqa: E402
from r2rdreamer.io import write_dataset  # noqa: E402


@pytest.fixture(scope="session")
def episodes() -> list[Episode]:
    return [make_episode(0), make_episode(1)]


@pytest.fixture(scope="session")
def written(tmp_path_factory, episodes) -> dict[str, Path]:
    """The sample episodes written once in every format (read-only: copy before damaging)."""
    root = tmp_path_factory.mktemp("datasets")
    paths = {"lerobot": root / "lerobot", "hdf5": root / "demo.hdf5", "folder": root / "folder"}
    for fmt, path in paths.items():
        write_dataset(iter(episodes), path, fmt)
    return paths


@pytest.fixture
def copy_of(written, tmp_path):
    """Return a fresh, writable copy of one written dataset."""

    def _copy(fmt: str) -> Path:
        src = written[fmt]
        dst = tmp_path / src.name
        if src.is_dir():
            shutil.copytree(src, dst)
        else:
            shutil.copy(src, dst)
        return dst

    return _copy

