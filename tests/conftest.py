"""Shared fixtures: small sample episodes and one written dataset per format."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

from _helpers import make_episode  # noqa: E402

from r2rdreamer.core.episode import Episode  # noqa: E402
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



@pytest.fixture(scope="session")
def sim_demo():
    """One recorded build_bridge demo at 160x120 (front camera) and the arm's model."""
    import numpy as np

    from r2rdreamer.robot.model import robot_model
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import record_demo
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    task = make_task("build_bridge")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (160, 120))
    rec = record_demo(env, task.sample_poses(np.random.default_rng(0)), "e", seed=0)
    yield rec.episode, robot_model(rec.episode.robot.description)
    rec.store.close()
    env.close()


@pytest.fixture(scope="session")
def source(sim_demo, tmp_path_factory):
    """``sim_demo``'s episode as a folder dataset: the augment tests' source."""
    ep, _ = sim_demo
    path = tmp_path_factory.mktemp("aug") / "src"
    write_dataset(iter([ep]), path, "folder")
    return path
