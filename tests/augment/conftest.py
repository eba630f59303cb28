"""The augment tests' source (a recorded build_bridge demo as a folder dataset) and one run of it."""

import pytest

from r2rdreamer.cli import main
from r2rdreamer.io import write_dataset


@pytest.fixture(scope="session")
def source(sim_demo, tmp_path_factory):
    ep, _ = sim_demo
    path = tmp_path_factory.mktemp("aug") / "src"
    write_dataset(iter([ep]), path, "folder")
    return path


@pytest.fixture(scope="session")
def run(source, tmp_path_factory):
    """``augment SRC --num 2 --seed 1 --previews 1`` in one local process."""
    out = tmp_path_factory.mktemp("aug") / "run"
    assert main(["augment", str(source), "--out", str(out), "--num", "2", "--seed", "1", "--previews", "1",
                 "--quiet"]) == 0
    return out
