"""Co-edit plans of recorded sim demos: judged by the simulator, rejections by reason, joint
smoothness, observation/action consistency, determinism across worker counts."""

import dataclasses
import json

import numpy as np
import pytest

from r2rdreamer.augment.render import frame_edits
from r2rdreamer.editing.config import EditConfig, MotionConfig, SamplingConfig, TransformRange, VariationConfig
from r2rdreamer.editing.sampling import Candidate, PlanFailure, Planner, Rejection
from r2rdreamer.editing.segments import GRASP, PLACE
from r2rdreamer.editing.session import plan_many
from r2rdreamer.editing.source import EditSource
from r2rdreamer.projection.video import ControlVideo
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.replay import Judge

STILL = EditConfig(sampling=SamplingConfig(objects={"default": TransformRange.zero()}),
                   variation=VariationConfig(robot_start=(0.0, 0.0)))


@pytest.fixture(scope="module")
def bridge(sim_demo):
    ep, robot = sim_demo
    poses = {k: np.asarray(v) for k, v in ep.provenance.extra["sim"]["initial_object_poses"].items()}
    return SourceScene(ep, robot), EditSource.from_scene(SourceScene(ep, robot)), poses


@pytest.mark.parametrize("name", ["pot_food", "bridge"])
def test_edited_plans_succeed_in_the_simulator(name, request):
    scene, source, poses = request.getfixturevalue(name)
    planner = Planner(source, scene.robot)
    task = "pot_food" if name == "pot_food" else "build_bridge"
    judge, moved = Judge(), []
    for i in range(3):
        plan = planner.plan(0, 0, i)
        assert not isinstance(plan, PlanFailure), plan
        result = judge.replay_commands(task, plan.initial_object_poses(poses), plan.q_start, plan.commands,
                                       plan.gripper_action)
        assert result.success, (i, result.reason, plan.group_offsets)
        # smooth joints: no step above the configured bound; IK reproduces the observed poses
        assert (np.abs(np.diff(plan.joint_positions, axis=0)) <= planner.max_joint_step).all()
        np.testing.assert_allclose(planner.max_joint_step, np.array([2.175] * 4 + [2.61] * 3) / 10.0)  # URDF limits, 10 fps
        fk = np.stack([scene.robot.T_base_ee(q) for q in plan.joint_positions[::10]])
        np.testing.assert_allclose(fk[:, :3, 3], plan.states[::10, :3, 3], atol=2e-3)
        moved.append(np.linalg.norm(plan.initial_transforms[plan.object_ids[0]][:2, 3]))
    assert max(moved) > 0.01  # the objects really moved


def test_held_objects_follow_the_edited_gripper_and_rest_where_released(pot_food):
    scene, source, _ = pot_food
    plan = Planner(source, scene.robot).plan(0, 0, 1)
    onion, pot = 1, 2
    j_onion, j_pot = plan.object_ids.index(onion), plan.object_ids.index(pot)
    X = plan.object_transforms
    inv_src = np.linalg.inv(source.states[plan.source_frames])
    carried = np.einsum("nij,njk->nik", plan.states, inv_src)  # T_ee_edit T_ee_src^-1
    held = [i for i, f in enumerate(plan.source_frames)
            if any(s.kind == GRASP and s.object == onion and s.event <= f < s.end for s in source.segments)]
    np.testing.assert_allclose(X[held, j_onion], carried[held], atol=1e-9)
    # before the onion is grasped it has its initial transform; the pot too until its grasp
    np.testing.assert_allclose(X[0, j_onion], plan.initial_transforms[onion])
    # after the onion lands in the pot it has the pot's transform, and rides with it later
    place_onion = next(s for s in source.segments if s.kind == PLACE and s.object == onion)
    after = int(np.flatnonzero(plan.source_frames == place_onion.end - 1)[-1])
    np.testing.assert_allclose(X[after, j_onion], X[after, j_pot], atol=1e-9)
    np.testing.assert_allclose(X[-1, j_onion], X[-1, j_pot], atol=1e-9)
    # actions and observations agree: in a regenerated motion the observed pose tracks the last
    # command like a servo, its error halving every frame (no jump to the command, no stall)
    for row in plan.segments:
        if row.lift is not None and row.start > 0:
            err = np.linalg.norm(plan.states[row.start:row.end, :3, 3] - plan.commands[row.start - 1:row.end - 1, :3, 3],
                                 axis=1)
            e0 = np.linalg.norm(plan.states[row.start - 1, :3, 3] - plan.commands[row.start - 1, :3, 3])
            np.testing.assert_allclose(err, e0 * 0.5 ** np.arange(1, len(err) + 1), atol=1e-9)


def test_the_unedited_plan_is_the_source_demo(bridge):
    scene, source, _ = bridge
    planner = Planner(source, scene.robot, STILL)
    plan = planner.plan(0, 0, 0)
    assert plan.attempts == 1 and plan.rejections == {}
    skills = [r for r in plan.segments if r.lift is None]
    for r in skills:
        np.testing.assert_allclose(plan.states[r.start:r.end], source.states[r.source_start:r.source_end], atol=1e-12)
        np.testing.assert_allclose(plan.commands[r.start:r.end], source.commands[r.source_start:r.source_end], atol=1e-12)
    assert all(np.allclose(T, np.eye(4)) for T in plan.initial_transforms.values())


def _candidate(planner, **offsets):
    """The source's start and camera with the given group offsets (others zero)."""
    groups = {g.root: np.asarray(offsets.get(g.root, np.zeros(6)), dtype=np.float64) for g in planner.groups}
    return Candidate(groups, planner.source.joints[0].copy(), planner.source.camera)


def test_infeasible_candidates_are_rejected_with_their_reason(pot_food):
    scene, source, _ = pot_food
    onion, pot, stove = (f"obj:{k}" for k in (1, 2, 3))
    planner = Planner(source, scene.robot)
    rng = np.random.default_rng(0)
    assert planner.static_rejection(_candidate(planner)) is None
    assert not isinstance(planner.check(_candidate(planner), rng), Rejection)
    # the onion moved onto the pot's spot: rejected by the sampler's static test, naming both
    d = source.pivots[2] - source.pivots[1]
    assert planner.static_rejection(_candidate(planner, **{onion: [d[0], d[1], 0, 0, 0, 0]})) == \
        Rejection("overlap", "onion and pot")
    # the onion moved beyond the arm's reach (table and view tests relaxed so that IK decides)
    loose = dataclasses.replace(planner.config, sampling=SamplingConfig(min_in_view=0.0, table=(-5.0, 5.0, -5.0, 5.0)))
    far = Planner(source, scene.robot, loose)
    result = far.check(_candidate(far, **{onion: [0.5, 0.3, 0, 0, 0, 0]}), rng)
    assert result.reason == "unreachable" and "grasp of onion" in result.detail
    # the stove lifted into the path the arm carries the onion along (SE(3) edits are allowed)
    top = source.states[[s.end - 1 for s in source.segments if s.kind == GRASP][0]][:3, 3]
    target = 0.5 * (top + source.pivots[2]) + [0.0, 0.0, 0.2]
    lift = target - source.pivots[3]
    assert planner.check(_candidate(planner, **{stove: [*lift, 0, 0, 0]}), rng).reason == "collision"
    # joint steps above the bound in the moved skills: retiming the motions cannot help
    jumpy = Planner(source, scene.robot, dataclasses.replace(STILL, motion=MotionConfig(max_joint_step=1e-3)))
    result = jumpy.check(_candidate(jumpy), rng)
    assert result.reason == "joint_jump" and result.detail.startswith("panda_joint")


def test_rejections_are_counted_and_a_hopeless_config_fails_cleanly(pot_food):
    scene, source, _ = pot_food
    crowded = EditConfig(sampling=SamplingConfig(objects={"default": TransformRange(x=(2.0, 2.0), y=(2.0, 2.0))},
                                                 attempts=3, placement_tries=5))
    result = Planner(source, scene.robot, crowded).plan(0, 0, 0)
    # every draw of every candidate is rejected by the sampler and counted, with its detail
    assert isinstance(result, PlanFailure) and result.attempts == 3 and sum(result.rejections.values()) == 15
    assert sum(result.details.values()) == 15 and all(":" in k for k in result.details)


def test_plans_are_identical_for_one_or_two_workers_and_feed_the_projection(bridge):
    scene, source, _ = bridge
    config = EditConfig()
    one = plan_many(source, scene.robot, config, 7, 0, 3, workers=1)
    two = plan_many(source, scene.robot, config, 7, 0, 3, workers=2)
    for a, b in zip(one, two):
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(x, np.ndarray):
                assert x.tobytes() == y.tobytes(), f.name
            elif f.name == "initial_transforms":
                assert all(x[k].tobytes() == y[k].tobytes() for k in x)
            elif f.name == "camera":
                assert x.K.tobytes() == y.K.tobytes() and x.T_world_cam.tobytes() == y.T_world_cam.tobytes()
            else:
                assert x == y, f.name
    assert one[0].source_frames.tobytes() != one[1].source_frames.tobytes() or \
        one[0].states.tobytes() != one[1].states.tobytes()  # different augment indices differ
    plan = one[0]
    json.dumps(plan.to_dict())  # provenance is plain data
    assert plan.actions(scene.episode.action_spec).shape == (plan.num_frames, 7)
    edits = list(frame_edits(plan))
    assert len(edits) == plan.num_frames
    video = ControlVideo(scene.prepare(stride=8), plan.camera)
    frame = video.frame(edits[len(edits) // 2])
    assert frame.rgb.shape == (120, 160, 3)
