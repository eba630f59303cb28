"""Look-alike objects found in a source's first frame, and the warning that a source moving one
of them needs an order rule."""

import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.editing.config import EditConfig
from r2rdreamer.editing.lookalike import look_alike_pairs, object_look
from r2rdreamer.editing.source import EditSource
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.workspace import workspace_config


def _box(centre, half, yaw, rgb, n=2000, seed=0):
    """Points on a box's visible faces (top and two sides), turned by ``yaw``, with one colour."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, (n, 3)) * half
    face = rng.integers(0, 3, n)
    p[face == 0, 2] = half[2]
    p[face == 1, 0] = -half[0]
    p[face == 2, 1] = -half[1]
    c, s = np.cos(yaw), np.sin(yaw)
    p = p @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + centre
    return p, np.tile(np.array(rgb, dtype=np.uint8), (n, 1))


def test_the_same_box_turned_elsewhere_looks_alike_and_another_colour_or_size_does_not():
    half = np.array([0.02, 0.03, 0.03])
    looks = {1: object_look(*_box([0.4, -0.2, 0.03], half, 0.0, (230, 230, 228))),
             2: object_look(*_box([0.55, 0.1, 0.03], half, 1.1, (233, 231, 228), seed=1)),
             3: object_look(*_box([0.5, 0.0, 0.03], half, 0.3, (20, 20, 20))),
             4: object_look(*_box([0.45, 0.2, 0.03], half * [1, 2, 1], 0.0, (230, 230, 228)))}
    np.testing.assert_allclose(looks[1].size, [0.06, 0.04, 0.06], atol=0.006)  # the box: 6 x 4 x 6 cm
    assert look_alike_pairs(looks) == [(1, 2)]
    with pytest.raises(ValueError, match=r"points and colours must both be \(N, 3\)"):
        object_look(np.zeros((5, 3)), np.zeros((4, 3)))


@pytest.fixture(scope="module")
def bridge_source(sim_demo):
    ep, robot = sim_demo
    return EditSource.from_scene(SourceScene(ep, robot))


def test_a_bridge_source_finds_its_white_boxes_and_asks_for_their_order(bridge_source, sim_demo):
    source = bridge_source
    assert [tuple(source.name(k) for k in p) for p in look_alike_pairs(source.looks)] == [("white_box_a", "white_box_b")]
    lines = source.order_warnings(EditConfig().sampling)
    assert lines == ["white_box_a and white_box_b look alike (colour and size): an edit that swaps their sides shows "
                     "the other one moving; keep their order with editing.sampling.order: "
                     "[{first: white_box_a, second: white_box_b, axis: y}]"]
    ep, _ = sim_demo
    poses = {k: np.asarray(v) for k, v in ep.provenance.extra["sim"]["initial_object_poses"].items()}
    ordered = workspace_config(EditConfig(), make_task("build_bridge"), poses)
    assert source.order_warnings(ordered.sampling) == []


def test_plan_prints_the_warning(source, capsys):
    assert main(["plan", str(source), "--num", "1"]) == 0
    out = capsys.readouterr().out
    assert "warning: white_box_a and white_box_b look alike" in out
