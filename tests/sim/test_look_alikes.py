"""Look-alike objects: found from their geoms, named by position, and nothing in a task depends
on which of them is which (build_bridge's two white boxes)."""

import numpy as np
import pytest

from r2rdreamer.sim.coverage import coverage
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demo
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.tasks.base import by_position, pose
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def test_look_alikes_are_the_objects_with_the_same_geoms():
    assert make_task("build_bridge").look_alikes() == [("white_box_a", "white_box_b")]
    for name in TASKS:
        if name != "build_bridge":
            assert make_task(name).look_alikes() == [], name


def test_by_position_names_a_group_by_world_y_and_leaves_the_rest():
    a, b, c = pose(0.4, 0.1, 0, 0.2), pose(0.5, -0.1, 0, -0.3), pose(0.6, 0.0, 0, 0)
    out = by_position({"a": a, "b": b, "c": c}, [("a", "b")])
    assert out["a"] is b and out["b"] is a and out["c"] is c
    kept = by_position({"a": b, "b": a, "c": c}, [("a", "b")])
    assert kept["a"] is b and kept["b"] is a


def test_coverage_matches_look_alikes_by_position():
    """Placements always show a at the smaller y; a held-out configuration with the two swapped
    is covered only when they are matched by position."""
    placements = [{"a": pose(0.4, y, 0, 0), "b": pose(0.5, y + 0.2, 0, 0)} for y in np.linspace(-0.3, 0.1, 9)]
    swapped = {"a": pose(0.5, 0.2, 0, 0), "b": pose(0.4, 0.0, 0, 0)}
    assert coverage([swapped], placements) == 0.0
    assert coverage([swapped], placements, look_alikes=[("a", "b")]) == 1.0


def test_the_bridge_expert_moves_the_box_at_the_smaller_y_whichever_is_which():
    task = make_task("build_bridge")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (64, 48))
    base = {"white_box_a": pose(0.55, 0.0, 0.03, 0.1), "white_box_b": pose(0.42, -0.2, 0.03, -0.2),
            "black_box": pose(0.43, 0.18, 0.015, 0.0)}
    assert task.valid(base)
    try:
        rec = record_demo(env, base, "swapped", seed=0)
        rec.store.close()
        assert rec.success, rec.reason
        end = env.object_poses()
        # white_box_b lay at the smaller y: it moved, white_box_a stayed
        assert np.linalg.norm(end["white_box_b"][:2, 3] - base["white_box_b"][:2, 3]) > 0.05
        assert np.linalg.norm(end["white_box_a"][:2, 3] - base["white_box_a"][:2, 3]) < 0.01
        assert env.stages() == {"a white box beside the other": True, "black_box on both white boxes": True}
    finally:
        env.close()


class _State:
    """A state with the given poses, everything upright and nothing touching."""

    def __init__(self, poses):
        self.poses = poses

    def pose(self, name):
        return self.poses[name]

    def upright(self, name):
        return True

    def touching(self, a, b):
        return False


@pytest.mark.parametrize("moved", ["white_box_a", "white_box_b"])
def test_the_bridge_stage_accepts_either_white_box_beside_the_other(moved):
    task = make_task("build_bridge")
    other = pose(0.5, 0.05, 0.03, 0.3)
    beside = other.copy()
    beside[:3, 3] -= 0.11 * other[:3, 1]  # on the other's -y side, 11 cm away
    still = {moved: beside, ({"white_box_a", "white_box_b"} - {moved}).pop(): other, "black_box": pose(0.4, 0.2, 0, 0)}
    assert task.stages(_State(still))["a white box beside the other"]
    apart = dict(still, **{moved: pose(0.4, -0.25, 0.03, 0)})
    assert not task.stages(_State(apart))["a white box beside the other"]


def test_sim_tasks_names_the_look_alikes_and_the_revision(capsys):
    import json

    from r2rdreamer.cli import main

    assert main(["sim", "tasks", "--json"]) == 0
    rows = {t["task"]: t for t in json.loads(capsys.readouterr().out)}
    assert rows["build_bridge"]["look_alikes"] == [["white_box_a", "white_box_b"]]
    assert rows["build_bridge"]["revision"] == 3 and rows["pot_food"]["revision"] == 2
    assert main(["sim", "tasks"]) == 0
    assert "look alike (named by world y, the smaller first): white_box_a, white_box_b" in capsys.readouterr().out
