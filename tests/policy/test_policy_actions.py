"""The policy's action target: axis-angle dataset actions re-encoded as rot6d and back."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.errors import InputError
from r2rdreamer.policy.actions import PolicyActions


def _actions(rotvecs: np.ndarray) -> np.ndarray:
    n = len(rotvecs)
    return np.concatenate([np.random.default_rng(0).uniform(-0.5, 0.5, (n, 3)), rotvecs,
                           np.linspace(0, 1, n)[:, None]], axis=1)


def test_rot6d_round_trips_the_dataset_pose_and_gripper():
    acts = PolicyActions.make(ActionSpec(), "rot6d")
    a = _actions(Rotation.random(20, random_state=1).as_rotvec())
    p = acts.to_policy(a.reshape(4, 5, 7))
    assert p.shape == (4, 5, 10) and p.dtype == np.float32
    T0, g0 = ActionSpec().decode(a)
    T1, g1 = acts.policy.decode(p.reshape(20, 10))
    np.testing.assert_allclose(T1, T0, atol=1e-6)
    np.testing.assert_allclose(g1, g0, atol=1e-7)


def test_the_two_axis_angle_writings_of_a_half_turn_give_one_policy_target():
    # a top-down gripper: a rotation of pi about a horizontal axis, written +r and -r
    r = np.array([[np.pi, 0.0, 0.0], [-np.pi, 0.0, 0.0]]) @ Rotation.from_euler("z", 0.3).as_matrix().T
    a = _actions(r)
    a[:, [0, 1, 2, 6]] = 0.2
    p = PolicyActions.make(ActionSpec(), "rot6d").to_policy(a)
    assert np.abs(a[0, 3:6] - a[1, 3:6]).max() > 6.0
    np.testing.assert_allclose(p[0], p[1], atol=1e-6)


def test_stats_cover_the_policy_columns_and_identity_passes_through():
    acts = PolicyActions.make(ActionSpec(), "rot6d")
    a = _actions(Rotation.random(50, random_state=2).as_rotvec())
    stats = acts.stats(a)
    assert {k: v.shape for k, v in stats.items() if k != "count"} == {k: (10,) for k in
                                                                       ("mean", "std", "min", "max", "q01", "q10",
                                                                        "q50", "q90", "q99")}
    assert np.all(stats["min"] <= stats["q50"]) and np.all(stats["q50"] <= stats["max"])
    joints = ActionSpec(kind="joint_position", joint_names=("a", "b"))
    same = PolicyActions.make(joints, "rot6d")
    assert same.identity and same.to_policy(np.ones((3, 3))).shape == (3, 3)
    with pytest.raises(InputError, match="columns"):
        acts.to_policy(np.ones((3, 9)))
