"""Transform groups (group-wise backtracking), rigid transforms, transit paths, configs."""

import numpy as np
import pytest

from r2rdreamer.core.mapping import from_mapping, to_mapping
from r2rdreamer.editing.binding import bind, rigid_transform
from r2rdreamer.editing.config import EditConfig, TransformRange
from r2rdreamer.editing.motion import path_length, retimed_frames, transit
from r2rdreamer.editing.segments import GRASP, MOTION, PLACE, Segment
from r2rdreamer.core.errors import InputError


def _pick_place(obj, targets, riders=()):
    return [Segment(GRASP, 0, 1, 0, obj, (), None, riders), Segment(MOTION, 1, 2, held=obj),
            Segment(PLACE, 2, 3, 2, obj, targets, obj, riders)]


def test_placements_follow_their_targets_and_riders_their_carrier():
    # pot_food: onion into the pot, then the pot (with the onion in it) onto the stove
    onion, pot, stove = 1, 2, 3
    segs = _pick_place(onion, (pot,)) + _pick_place(pot, (stove,), riders=(onion,))
    b = bind(segs, [onion, pot, stove])
    assert b.skill_group == {0: "obj:1", 2: "obj:2", 3: "obj:2", 5: "obj:3"}
    assert len(b.groups) == 3  # nothing ties two objects' initial poses together


def test_a_table_placement_fixed_by_a_later_skill_is_not_moved_independently():
    # build_bridge: pillar a goes on the table, then the plank rests on pillars a and b
    a, b_, plank = 1, 2, 3
    segs = _pick_place(a, ()) + _pick_place(plank, (a, b_))
    b = bind(segs, [a, b_, plank])
    assert b.groups["obj:2"] == ("obj:2", "place:2")  # a's placement merged with b's pose
    assert b.skill_group[2] == "obj:2" and b.skill_group[5] == "obj:2"
    assert b.skill_group[0] == "obj:1"  # a's grasp still follows a's own initial pose
    # without the later skill the placement is its own (table) variable
    assert bind(_pick_place(a, ()), [a, b_]).skill_group[2] == "place:2"


def test_objects_resting_on_one_another_share_one_transform():
    b = bind(_pick_place(1, (3,)), [1, 2, 3], together=[(1, 2)])
    assert b.object_group[1] == b.object_group[2] == "obj:1"


def test_rigid_transform_turns_about_the_pivot():
    pivot = np.array([0.5, 0.1, 0.0])
    T = rigid_transform([0.1, 0.0, 0.0, 0.0, 0.0, np.pi / 2], pivot)
    np.testing.assert_allclose(T[:3, :3] @ pivot + T[:3, 3], pivot + [0.1, 0, 0], atol=1e-12)
    p = pivot + [0.1, 0, 0]
    np.testing.assert_allclose(T[:3, :3] @ p + T[:3, 3], pivot + [0.1, 0.1, 0], atol=1e-12)


def test_transit_lifts_moves_and_lowers_to_the_exact_target():
    A, B = np.eye(4), np.eye(4)
    A[:3, 3], B[:3, 3] = (0.4, 0.2, 0.1), (0.5, -0.2, 0.15)
    poses = transit(A, B, z=0.3, num=30)
    assert poses.shape == (30, 4, 4)
    np.testing.assert_array_equal(poses[-1], B)
    z = poses[:, 2, 3]
    assert z.max() == pytest.approx(0.3) and z.min() >= 0.1 - 1e-12
    top = np.flatnonzero(np.isclose(z, 0.3))
    # xy only changes at the transit height
    xy = poses[:, :2, 3]
    assert np.allclose(xy[: top[0]], A[:2, 3]) and np.allclose(xy[top[-1] + 1:], B[:2, 3])
    assert path_length(np.concatenate([A[None], poses]), 0.1) == pytest.approx(0.2 + np.hypot(0.1, 0.4) + 0.15, rel=1e-6)


def test_retiming_keeps_the_source_speed():
    assert retimed_frames(0.5, 20, 1.0, speed=0.01, min_frames=3) == 40
    assert retimed_frames(0.0, 5, 0.3, speed=0.01, min_frames=3) == 30  # the source paused: default speed
    assert retimed_frames(0.5, 20, 0.0, speed=0.01, min_frames=3) == 3


def test_config_round_trips_and_names_the_bad_field():
    config = EditConfig.from_dict({"sampling": {"objects": {"pot": {"x": [-0.2, 0.2]}}, "attempts": 10},
                                   "motion": {"lifts": [0.0, 0.1]}})
    assert config.sampling.range_of("pot").x == (-0.2, 0.2)
    assert config.sampling.range_of("onion") == TransformRange()
    assert EditConfig.from_dict(to_mapping(config)) == config
    bad = [({"sampling": {"objects": {"pot": {"x": [0.1]}}}}, r"editing.sampling.objects.pot.x: must have 2 entries"),
           ({"sampling": {"objects": {"pot": {"x": [0.2, 0.1]}}}}, r"editing.sampling.objects.pot: x: low 0.2 is above"),
           ({"motion": {"lift": [0.1]}}, r"editing.motion: unknown key 'lift'"),
           ({"sampling": {"attempts": 0}}, r"editing.sampling: attempts must be at least 1"),
           ({"sampling": {"attempts": 2.5}}, r"editing.sampling.attempts: must be a number \(integer\)"),
           ({"variation": {"robot_start": "wide"}}, r"editing.variation.robot_start: must be a list")]
    for data, message in bad:
        with pytest.raises(InputError, match=message):
            EditConfig.from_dict(data)
    with pytest.raises(InputError, match="cfg: must be a mapping"):
        from_mapping(TransformRange, [1, 2], "cfg")
