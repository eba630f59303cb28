"""Co-editing for every source: placement regions, retimed motions, the half-turn-equivalent grasp,
rejection details and advice, and the pot_food source that once yielded no plan."""

import dataclasses

import numpy as np
import pytest

from r2rdreamer.editing.config import EditConfig, MotionConfig, PlacementRegion, SamplingConfig
from r2rdreamer.editing.diagnose import Rejection, advice
from r2rdreamer.editing.kinematics import half_turn
from r2rdreamer.editing.sampling import Candidate, PlanFailure, Planner
from r2rdreamer.editing.segments import PLACE
from r2rdreamer.editing.source import EditSource
from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demos
from r2rdreamer.sim.replay import Judge
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.workspace import workspace_config
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def test_placement_regions_parse_and_bad_ones_name_their_field():
    cfg = EditConfig.from_dict({"sampling": {"regions": {"pot": {"x": [0.3, 0.6], "y": [-0.3, 0.3], "yaw": [-1, 1]}}}})
    region = cfg.sampling.regions["pot"]
    assert region == PlacementRegion((0.3, 0.6), (-0.3, 0.3), (-1.0, 1.0))
    assert region.contains(np.array([0.45, 0.0])) and not region.contains(np.array([0.7, 0.0]))
    with pytest.raises(InputError, match=r"editing\.sampling\.regions\.pot: x: low 0.6 is above high 0.3"):
        EditConfig.from_dict({"sampling": {"regions": {"pot": {"x": [0.6, 0.3], "y": [0, 1]}}}})
    with pytest.raises(InputError, match=r"editing\.sampling\.regions\.pot\.y: must have 2 entries"):
        EditConfig.from_dict({"sampling": {"regions": {"pot": {"x": [0.3, 0.6], "y": [0]}}}})
    with pytest.raises(InputError, match=r"editing\.sampling\.regions\.pot: unknown key 'z'"):
        EditConfig.from_dict({"sampling": {"regions": {"pot": {"x": [0, 1], "y": [0, 1], "z": [0, 0]}}}})


def test_placements_land_in_their_regions_and_an_unknown_object_is_refused(pot_food):
    scene, source, _ = pot_food
    regions = {"pot": PlacementRegion((0.33, 0.63), (-0.28, 0.28), (-0.5, 0.5)),
               "onion": PlacementRegion((0.33, 0.63), (-0.28, 0.28))}
    planner = Planner(source, scene.robot, EditConfig(sampling=SamplingConfig(regions=regions)))
    rng = np.random.default_rng(0)
    centres = []
    for _ in range(40):
        c = planner.draw(rng)
        assert isinstance(c, Candidate), c
        _, initial = planner.transforms(c)
        for k, name in ((1, "onion"), (2, "pot")):
            centre = transform_points(initial[k], source.pivots[k][None])[0]
            assert regions[name].contains(centre[:2]), (name, centre)
        centres.append(transform_points(initial[2], source.pivots[2][None])[0])
        yaw = np.arctan2(initial[2][1, 0], initial[2][0, 0])
        assert -0.5 - 1e-9 <= yaw <= 0.5 + 1e-9
    spread = np.ptp(np.array(centres)[:, :2], axis=0)
    assert (spread > 0.15).all()  # far beyond the default +-0.1 m about the source
    bad = EditConfig(sampling=SamplingConfig(regions={"kettle": PlacementRegion((0, 1), (0, 1))}))
    with pytest.raises(InputError, match=r"editing\.sampling\.regions\.kettle: no object named 'kettle'"):
        Planner(source, scene.robot, bad)


def test_a_motion_too_fast_for_the_joints_is_retimed_not_rejected(pot_food):
    scene, source, _ = pot_food
    base = Planner(source, scene.robot)
    plan = base.plan(0, 0, 0)
    steps = np.abs(np.diff(plan.joint_positions, axis=0)).max(axis=1)
    motion = np.zeros(len(steps), bool)
    for row in plan.segments:
        if row.lift is not None:
            motion[row.start:row.end - 1] = True
    # a bound the skills meet (their source timing is kept) but the motions do not
    bound = 0.5 * (steps[~motion].max() + steps[motion].max())
    assert steps[motion].max() > bound > steps[~motion].max()
    c = _candidate_of(base, plan)
    strict = dataclasses.replace(EditConfig(), motion=MotionConfig(max_joint_step=float(bound), retime_rounds=0))
    assert Planner(source, scene.robot, strict).check(c, np.random.default_rng(0)).reason == "joint_jump"
    slow = Planner(source, scene.robot, dataclasses.replace(strict, motion=MotionConfig(max_joint_step=float(bound))))
    traj, q, _ = slow.check(c, np.random.default_rng(0))
    assert (np.abs(np.diff(q, axis=0)) <= bound + 1e-12).all()
    assert len(traj) > plan.num_frames  # the motions got longer, the skills kept their frames
    assert [r.end - r.start for r in traj.segments if r.lift is None] == \
        [r.end - r.start for r in plan.segments if r.lift is None]


def _candidate_of(planner: Planner, plan) -> Candidate:
    offsets = {g: np.asarray(v) for g, v in plan.group_offsets.items()}
    return Candidate(offsets, plan.q_start, plan.camera)


def test_a_grasp_turned_by_a_half_turn_keeps_the_wrist_near_the_source(pot_food):
    scene, source, _ = pot_food
    planner = Planner(source, scene.robot)
    plain = Planner(source, scene.robot, dataclasses.replace(EditConfig(), motion=MotionConfig(grip_symmetry=None)))
    flip = half_turn(np.array([0.0, 0.0, 1.0]))
    turned = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi - 0.3])  # almost a half turn about each object's centre
    # only the onion turned: its placement in the pot is not, so turning the grasp would not help
    offsets = {g.root: np.zeros(6) for g in planner.groups}
    c = Candidate({**offsets, "obj:1": turned}, source.joints[0].copy(), source.camera)
    assert all(np.allclose(F, np.eye(4)) for F in planner.turns(planner.transforms(c)[0]).values())
    # every object turned: each carry is done with the gripper turned back by half a turn
    c = Candidate({g: turned for g in offsets}, source.joints[0].copy(), source.camera)
    skills, _ = planner.transforms(c)
    turns = planner.turns(skills)
    assert sorted(turns) == [j for j, s in enumerate(planner.segs) if s.is_skill]
    assert all(np.allclose(F, flip, atol=1e-12) for F in turns.values())
    traj, q, X = planner.check(c, np.random.default_rng(0))

    def wrist_change(traj, q) -> float:
        """Largest change of the wrist joint from the source's, over the skills' events."""
        events = [s.event for s in planner.segs if s.is_skill]
        at = [int(np.flatnonzero(traj.source_frames == e)[0]) for e in events]
        return float(np.abs(q[at, 6] - source.joints[events, 6]).max())

    assert wrist_change(traj, q) < 1.0  # the objects turned by 2.8 rad
    result = plain.check(c, np.random.default_rng(0))  # without the turn the wrist unwinds, if it can at all
    assert isinstance(result, Rejection) or wrist_change(result[0], result[1]) > 2.0
    # each object lands where its placement puts it: it follows the hand, not the turn
    for j, s in enumerate(planner.segs):
        if s.kind == PLACE:
            after = int(np.flatnonzero(traj.source_frames == s.end - 1)[-1])
            np.testing.assert_allclose(X[after, planner.ids.index(s.object)], skills[j], atol=1e-9)


def test_advice_names_the_commonest_cause_and_the_setting_to_change():
    lines = advice({"joint_jump: panda_joint7 in the grasp of pot": 12, "overlap: onion and pot": 3,
                    "collision: in the motion to the grasp of pot": 1, "off_table: onion": 1}, top=3)
    assert len(lines) == 3
    assert lines[0].startswith("joint_jump: panda_joint7 in the grasp of pot (12 candidates): ")
    assert "max_joint_step" in lines[0] and "clearance" in lines[1]
    assert Rejection("overlap", "onion and pot").key == "overlap: onion and pot"
    motion = advice({"joint_jump: panda_joint7 in the motion to the grasp of pot": 2})[0]
    assert "retime_rounds" in motion and "source timing" not in motion


@pytest.fixture(scope="module")
def pot_food_9127():
    """The pot_food source of ``sim record --task pot_food --episodes 1 --seed 9127 --size 160x120``."""
    env = TabletopEnv(make_task("pot_food"), DEFAULT_CAMERAS[:1], (160, 120))
    ep = next(record_demos(env, 1, 9127))
    scene = SourceScene(ep, robot_model(ep.robot.description)).prepare(stride=4)
    yield ep, scene
    env.close()


def test_the_pot_food_source_of_seed_9127_plans_with_the_default_config(pot_food_9127):
    """It once yielded no plan in 500 candidates (every one rejected for joint_jump or overlap)."""
    ep, scene = pot_food_9127
    source = EditSource.from_scene(scene)
    planner = Planner(source, scene.robot)
    plans = [planner.plan(0, 0, i) for i in range(10)]
    assert not any(isinstance(p, PlanFailure) for p in plans), [p.rejections for p in plans]
    assert sum(p.attempts for p in plans) <= 30
    poses = {k: np.asarray(v) for k, v in ep.provenance.extra["sim"]["initial_object_poses"].items()}
    judge = Judge()
    for p in plans[:3]:
        assert (np.abs(np.diff(p.joint_positions, axis=0)) <= planner.max_joint_step + 1e-12).all()
        r = judge.replay_commands("pot_food", p.initial_object_poses(poses), p.q_start, p.commands, p.gripper_action)
        assert r.success, r.reason
    # over the whole workspace too
    wide = Planner(source, scene.robot, workspace_config(EditConfig(), make_task("pot_food"), poses))
    plan = wide.plan(0, 0, 0)
    assert not isinstance(plan, PlanFailure), plan.rejections


def test_objects_standing_close_are_not_one_group_but_one_resting_on_another_is():
    from r2rdreamer.editing.feasibility import overlapping_pairs, resting_pairs

    grid = np.stack(np.meshgrid(np.linspace(0, 0.1, 21), np.linspace(0, 0.1, 21)), -1).reshape(-1, 2)
    box = np.column_stack([grid, np.full(len(grid), 0.02)])
    beside = box + [0.104, 0.0, 0.0]  # 4 mm apart: too close for the clearance, but side by side
    cloth = box * [1.0, 1.0, 0.0] + [0.02, 0.0, 0.05]  # draped over the box's top
    points = {1: box, 2: beside, 3: cloth}
    assert (1, 2) in overlapping_pairs(points, 0.005, 0.01)
    assert resting_pairs(points, 0.005) == {(1, 3), (2, 3)}
