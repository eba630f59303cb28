import pytest

from r2rdreamer.cli import main


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """One scripted build_bridge demo at 64x64, front camera."""
    root = tmp_path_factory.mktemp("policy")
    assert main(["sim", "record", "--task", "build_bridge", "--episodes", "1", "--seed", "3", "--out",
                 str(root / "src"), "--size", "64x64", "--cameras", "front", "--quiet"]) == 0
    return root / "src"


@pytest.fixture(scope="session")
def two_demos(tmp_path_factory):
    """Two scripted build_bridge demos at 64x64 (the objects placed apart), front camera."""
    root = tmp_path_factory.mktemp("policy2")
    assert main(["sim", "record", "--task", "build_bridge", "--episodes", "2", "--seed", "3", "--out",
                 str(root / "src"), "--size", "64x64", "--cameras", "front", "--quiet"]) == 0
    return root / "src"
