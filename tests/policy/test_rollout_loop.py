"""The closed loop itself, without a learned model: a policy that plays back its demo's actions
(re-encoded as the policy's rot6d targets, decoded by the rollout) solves the task from the
demo's configuration. If this failed, no trained policy could pass the ladder's first rung."""

import numpy as np
import pytest
import torch

from r2rdreamer.io import open_dataset
from r2rdreamer.policy.actions import PolicyActions


class PlayBack:
    """``select_action`` returns the demo's action ``t`` at the t-th call, in the policy's layout,
    for every row of the batch."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions, self.t = torch.from_numpy(actions), 0
        self.config = type("Config", (), {"device": "cpu"})()

    def reset(self) -> None:
        self.t = 0

    def select_action(self, obs):
        rows = len(obs["task"])
        assert obs["observation.state"].shape == (rows, 8)
        assert obs["observation.images.front"].shape == (rows, 3, 64, 64)
        a = self.actions[min(self.t, len(self.actions) - 1)]
        self.t += 1
        return a.expand(rows, -1)


def test_playing_the_demo_back_through_the_rollout_loop_solves_it(dataset):
    import r2rdreamer.sim  # noqa: F401
    from r2rdreamer.policy.closed_loop import run_block
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.provenance import start_state
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    ep = open_dataset(dataset).episode(0)
    actions = PolicyActions.make(ep.action_spec, "rot6d")
    start = start_state(ep)
    meta = {"camera_key": "observation.images.front", "instruction": ep.task}
    envs = [TabletopEnv(make_task(start.task), DEFAULT_CAMERAS[:1], (64, 64)) for _ in range(2)]
    frames = {1: []}
    try:  # two trials in one lockstep block, each on its own simulator
        trials = run_block(envs, PlayBack(actions.to_policy(ep.actions)), lambda o: o, lambda a: a, actions.policy,
                           meta, "front", [(0, start.poses), (1, start.poses)], int(1.5 * ep.num_frames), 0, frames)
    finally:
        for env in envs:
            env.close()
    assert [t.index for t in trials] == [0, 1]
    for trial in trials:
        assert trial.success, trial.reason
        assert trial.steps <= ep.num_frames + 10  # solved when the demo is, not by luck later
        # the demo is the expert's: its first close is where the expert grasps, within the controller's lag
        assert trial.first_close and trial.grasp_error_m is not None and trial.grasp_error_m < 0.01
    same = {k: v for k, v in trials[0].to_dict().items() if k != "index"}
    assert same == {k: v for k, v in trials[1].to_dict().items() if k != "index"}  # two simulators, one outcome
    assert len(frames[1]) == trials[1].steps  # one frame per control step of the trial it belongs to


def test_a_trial_that_never_closes_the_gripper_has_no_first_grasp_and_one_that_closes_early_is_far(dataset):
    import r2rdreamer.sim  # noqa: F401
    from r2rdreamer.policy.closed_loop import run_block
    from r2rdreamer.policy.rollout import first_grasp_summary
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.provenance import start_state
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    ep = open_dataset(dataset).episode(0)
    actions = PolicyActions.make(ep.action_spec, "rot6d")
    start = start_state(ep)
    meta = {"camera_key": "observation.images.front", "instruction": ep.task}
    held = actions.to_policy(ep.actions[:1].repeat(20, axis=0))  # stay at the start pose
    closing = held.copy()
    closing[:, -1] = 1.0  # ... and close the gripper there, far above every object
    env = TabletopEnv(make_task(start.task), DEFAULT_CAMERAS[:1], (64, 64))
    try:
        open_trial, = run_block([env], PlayBack(held), lambda o: o, lambda a: a, actions.policy, meta, "front",
                                [(0, start.poses)], 20, 0)
        closed_trial, = run_block([env], PlayBack(closing), lambda o: o, lambda a: a, actions.policy, meta, "front",
                                  [(1, start.poses)], 20, 0)
    finally:
        env.close()
    assert open_trial.first_close == () and open_trial.grasp_error_m is None
    assert closed_trial.grasp_error_m > 0.1  # the start pose is well above the first grasp
    T_start, _ = ep.action_spec.decode(ep.actions[:1])
    assert np.allclose(closed_trial.first_close, T_start[0][:3, 3], atol=0.01)  # closed at once, where it held
    offset = np.asarray(closed_trial.grasp_offset)
    assert offset.shape == (3,) and np.linalg.norm(offset) == pytest.approx(closed_trial.grasp_error_m, abs=1e-4)
    assert offset[2] > 0.1 and open_trial.grasp_offset == ()  # closed above the grasp: a positive height offset
    assert first_grasp_summary([open_trial, closed_trial]) == {
        "closed": 1, "trials": 2, "error_m": [round(closed_trial.grasp_error_m, 4)] * 3,
        "xy_error_m": [round(float(np.hypot(*offset[:2])), 4)] * 3, "z_offset_m": [round(float(offset[2]), 4)] * 3}
