import pytest

from r2rdreamer.cli import main


def _record(tmp_path_factory, name: str, episodes: int):
    """Scripted build_bridge demos at 64x64 (seed 3), front camera."""
    root = tmp_path_factory.mktemp(name)
    assert main(["sim", "record", "--task", "build_bridge", "--episodes", str(episodes), "--seed", "3", "--out",
                 str(root / "src"), "--size", "64x64", "--cameras", "front", "--quiet"]) == 0
    return root / "src"


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """One scripted build_bridge demo."""
    return _record(tmp_path_factory, "policy", 1)


@pytest.fixture(scope="session")
def two_demos(tmp_path_factory):
    """Two scripted build_bridge demos (the objects placed apart)."""
    return _record(tmp_path_factory, "policy2", 2)
