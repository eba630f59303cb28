"""Skill / motion parsing on recorded demos of every task, and the manual override."""

import functools

import numpy as np
import pytest

from r2rdreamer.editing.config import EditConfig
from r2rdreamer.editing.segments import (GRASP, MOTION, PLACE, ParseConfig, Segment, format_table,
                                         gripper_events, manual_segments, parse_segments)
from r2rdreamer.core.errors import InputError
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demo
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS

# what each scripted expert does: (grasped, placed onto) per pick-and-place, by object name
EXPECTED = {
    "pot_food": [("onion", ("pot",)), ("pot", ("stove",))],
    "build_bridge": [("white_box_a", ()), ("black_box", ("white_box_a", "white_box_b"))],
    "hang_cup": [("cup_a", ("rack",)), ("cup_b", ("rack",))],
    "cover_object": [("cloth", ("black_box",))],
}


@functools.lru_cache(maxsize=None)
def _parse(task_name):
    task = make_task(task_name)
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (160, 120))
    rec = record_demo(env, task.sample_poses(np.random.default_rng(0)), "e", seed=0)
    ep = rec.episode
    source = SourceScene(ep, robot_model(ep.robot.description))
    segments = parse_segments(ep.robot.T_world_ee, ep.robot.gripper,
                              lambda t: {k: p.points for k, p in source.frame(t).lifted.objects.items()})
    rec.store.close()
    env.close()
    return ep, segments


@pytest.mark.parametrize("task_name", sorted(EXPECTED))
def test_automatic_parse_finds_every_grasp_and_placement(task_name):
    ep, segments = _parse(task_name)
    print(f"\n{task_name}\n{format_table(segments, ep.object_names)}")
    names = ep.object_names
    skills = [s for s in segments if s.is_skill]
    found = [(names[g.object], tuple(names[k] for k in p.targets)) for g, p in zip(skills[::2], skills[1::2])]
    assert [s.kind for s in skills] == [GRASP, PLACE] * len(EXPECTED[task_name])
    assert found == EXPECTED[task_name]
    # segments tile the episode in order, skills contain their events, motions carry what is held
    assert segments[0].start == 0 and segments[-1].end == ep.num_frames
    assert all(a.end == b.start for a, b in zip(segments, segments[1:]))
    assert all(s.start <= s.event < s.end for s in skills)
    for prev, seg in zip(segments, segments[1:]):
        if seg.kind == MOTION:
            assert seg.held == (prev.object if prev.kind == GRASP else None)


def test_an_object_resting_on_the_carried_one_rides_with_it():
    ep, segments = _parse("pot_food")
    onion, pot = 1, 2
    grasp_pot = next(s for s in segments if s.kind == GRASP and s.object == pot)
    assert grasp_pot.riders == (onion,)
    assert "onion" in format_table(segments, ep.object_names).splitlines()[5 + 1]


def test_gripper_events_and_an_empty_grasp():
    assert gripper_events(np.array([0, 0, 1, 1, 0.2, 0.9])) == [(2, GRASP), (4, PLACE), (5, GRASP)]
    T = np.tile(np.eye(4), (6, 1, 1))
    T[:, 0, 3] = np.arange(6) * 0.1  # the end-effector moves 10 cm per frame
    segs = parse_segments(T, np.array([0, 0, 1, 1, 0, 0.0]), lambda t: {1: np.array([[1.0, 1.0, 1.0]])},
                          ParseConfig(approach_radius=0.05))
    assert [s.kind for s in segs] == [MOTION, GRASP, MOTION, PLACE, MOTION]
    assert segs[1].object is None  # nothing within grasp_radius: reported, not guessed
    assert "?" in format_table(segs)


def test_manual_segments_replace_the_parse_and_bad_ones_name_the_field():
    """A manual parse goes through the config parser (types, unknown and missing keys), then
    through the frame and object checks; every error names the entry."""
    ids = {"onion": 1, "pot": 2}

    def parsed(spec):
        return EditConfig.from_dict({"segments": spec}).segments

    segs = manual_segments(parsed([{"kind": "grasp", "start": 10, "end": 20, "object": "onion"},
                                   {"kind": "place", "start": 30, "end": 40, "targets": ["pot"]}]), 50, ids)
    assert segs == [Segment(MOTION, 0, 10), Segment(GRASP, 10, 20, 15, 1), Segment(MOTION, 20, 30, held=1),
                    Segment(PLACE, 30, 40, 35, 1, (2,), 1), Segment(MOTION, 40, 50)]
    bad = [
        ([{"kind": "push", "start": 0, "end": 5}], r"editing.segments\[0\].kind: must be one of 'grasp', 'place'"),
        ([{"kind": "grasp", "start": 0, "end": 60}], r"editing.segments\[0\]: needs 0 <= start <= event < end <= 50"),
        ([{"kind": "grasp", "start": 0, "end": 5, "object": "cup"}], r"editing.segments\[0\].object: no object named 'cup'"),
        ([{"kind": "grasp", "start": 0}], r"editing.segments\[0\]: missing required key 'end'"),
        ([{"kind": "grasp", "start": 0.5, "end": 9}], r"editing.segments\[0\].start: must be a number \(integer\)"),
        ([{"kind": "grasp", "start": 0, "end": 9}, {"kind": "place", "start": 5, "end": 12}],
         r"editing.segments\[1\]: starts at 5, before the previous skill ends \(9\)"),
        ([{"kind": "grasp", "start": 0, "end": 5, "obj": "pot"}], r"editing.segments\[0\]: unknown key 'obj'"),
    ]
    for spec, message in bad:
        with pytest.raises(InputError, match=message):
            manual_segments(parsed(spec), 50, ids)
