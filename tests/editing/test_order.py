"""Order rules (``editing.sampling.order``): parsed and validated, kept by every edit, counted
when broken, and set by the workspace config for look-alike objects."""

import dataclasses
from collections import Counter

import numpy as np
import pytest

from r2rdreamer.core.errors import InputError
from r2rdreamer.editing.config import EditConfig, OrderRule
from r2rdreamer.editing.sampling import Candidate, Planner
from r2rdreamer.editing.source import EditSource
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.workspace import workspace_config


def test_order_rules_parse_and_bad_ones_name_their_field():
    cfg = EditConfig.from_dict({"sampling": {"order": [{"first": "a", "second": "b"}]}})
    assert cfg.sampling.order == (OrderRule("a", "b", "y"),)
    assert OrderRule("a", "b", "x").holds(np.array([0.1, 0.5]), np.array([0.2, 0.0]))
    assert not OrderRule("a", "b", "y").holds(np.array([0.1, 0.5]), np.array([0.2, 0.0]))
    with pytest.raises(InputError, match=r"editing\.sampling\.order\[0\]: axis must be one of \('x', 'y'\), got 'z'"):
        EditConfig.from_dict({"sampling": {"order": [{"first": "a", "second": "b", "axis": "z"}]}})
    with pytest.raises(InputError, match=r"editing\.sampling\.order\[0\]: first and second are the same object"):
        EditConfig.from_dict({"sampling": {"order": [{"first": "a", "second": "a"}]}})


@pytest.fixture(scope="module")
def bridge(sim_demo):
    ep, robot = sim_demo
    poses = {k: np.asarray(v) for k, v in ep.provenance.extra["sim"]["initial_object_poses"].items()}
    return SourceScene(ep, robot), EditSource.from_scene(SourceScene(ep, robot)), poses


def _centre_y(planner, c, name):
    _, initial = planner.transforms(c)
    k = next(k for k in planner.ids if planner.source.name(k) == name)
    return transform_points(initial[k], planner.source.pivots[k][None])[0][1]


def test_workspace_edits_keep_the_look_alikes_in_their_source_order(bridge):
    scene, source, poses = bridge
    assert poses["white_box_a"][1, 3] < poses["white_box_b"][1, 3]
    config = workspace_config(EditConfig(), make_task("build_bridge"), poses)
    assert config.sampling.order == (OrderRule("white_box_a", "white_box_b", "y"),)
    # the task gives each white box its own band; over one shared region they can swap
    regions = config.sampling.regions
    a, b = regions["white_box_a"], regions["white_box_b"]
    shared = dataclasses.replace(a, x=(min(a.x[0], b.x[0]), max(a.x[1], b.x[1])),
                                 y=(min(a.y[0], b.y[0]), max(a.y[1], b.y[1])))
    regions = {**regions, "white_box_a": shared, "white_box_b": dataclasses.replace(shared, yaw=b.yaw)}
    config = dataclasses.replace(config, sampling=dataclasses.replace(config.sampling, regions=regions))
    ordered = Planner(source, scene.robot, config)
    free = Planner(source, scene.robot, dataclasses.replace(
        config, sampling=dataclasses.replace(config.sampling, order=())))
    rejections, rng, swapped = Counter(), np.random.default_rng(0), 0
    for _ in range(30):
        c = ordered.draw(rng, rejections)
        assert isinstance(c, Candidate), c
        assert _centre_y(ordered, c, "white_box_a") < _centre_y(ordered, c, "white_box_b")
        f = free.draw(rng)
        swapped += _centre_y(free, f, "white_box_a") > _centre_y(free, f, "white_box_b")
    assert rejections["out_of_order"] > 0
    assert swapped > 0  # without the rule the shared region does swap them


def test_an_order_rule_naming_an_unknown_object_is_refused(bridge):
    scene, source, _ = bridge
    bad = EditConfig.from_dict({"sampling": {"order": [{"first": "white_box_a", "second": "kettle"}]}})
    with pytest.raises(InputError, match=r"editing\.sampling\.order\[0\]\.second: no object named 'kettle'"):
        Planner(source, scene.robot, bad)
