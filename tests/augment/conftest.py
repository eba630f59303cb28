"""One local run of the augment tests' source (``source``, in the top-level conftest)."""

import pytest

from r2rdreamer.cli import main


@pytest.fixture(scope="session")
def run(source, tmp_path_factory):
    """``augment SRC --num 2 --seed 1 --previews 1`` in one local process."""
    out = tmp_path_factory.mktemp("aug") / "run"
    assert main(["augment", str(source), "--out", str(out), "--num", "2", "--seed", "1", "--previews", "1",
                 "--quiet"]) == 0
    return out
