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


def test_a_dimension_that_barely_moves_is_not_stretched_to_the_whole_range():
    from r2rdreamer.policy.actions import floor_spread

    rng = np.random.default_rng(3)
    a = np.stack([rng.uniform(0.3, 0.5, 100), 1e-4 * rng.standard_normal(100), np.full(100, 0.7)], axis=1)
    stats = {"min": a.min(0), "max": a.max(0), "mean": a.mean(0), "std": a.std(0),
             "q01": np.quantile(a, 0.01, 0), "q99": np.quantile(a, 0.99, 0), "count": np.array([100])}
    out = floor_spread(stats, 0.01)
    np.testing.assert_allclose(out["max"] - out["min"], [stats["max"][0] - stats["min"][0], 0.01, 0.01])
    np.testing.assert_allclose((out["max"] + out["min"])[1:] / 2, ((stats["max"] + stats["min"]) / 2)[1:])
    np.testing.assert_array_equal([out["min"][0], out["max"][0], out["std"][0]],
                                  [stats["min"][0], stats["max"][0], stats["std"][0]])
    assert np.all(out["std"][1:] == 0.005) and np.all(out["q99"] - out["q01"] >= 0.01 - 1e-12)
    # the noise of the narrow dimension now normalises to a few hundredths, not to [-1, 1]
    scaled = 2 * (a[:, 1] - out["min"][1]) / (out["max"][1] - out["min"][1]) - 1
    assert np.abs(scaled).max() < 0.1
    assert floor_spread(stats, 0.0)["min"] is stats["min"] or np.array_equal(floor_spread(stats, 0.0)["min"],
                                                                             stats["min"])


def test_a_one_wide_feature_read_as_a_window_keeps_its_axis():
    """lerobot returns a (1,)-shaped feature read at two timestamps as (2,); the policy needs
    (2, 1), as for any other width. Wider features and the action pass through as read."""
    import torch

    from r2rdreamer.policy.actions import ReencodedDataset

    class Base:  # the part of LeRobotDataset that ReencodedDataset reads
        delta_timestamps = {"observation.state": [-0.1, 0.0], "observation.wide": [-0.1, 0.0],
                            "action": [0.0, 0.1, 0.2]}
        meta = type("Meta", (), {"features": {"observation.state": {"shape": [1]}, "observation.wide": {"shape": [3]},
                                              "action": {"shape": [7]}}})()

        def __len__(self):
            return 1

        def __getitem__(self, i):
            return {"observation.state": torch.tensor([0.25, 0.5]), "observation.wide": torch.zeros(2, 3),
                    "action": torch.from_numpy(_actions(np.zeros((3, 3))))}

    item = ReencodedDataset(Base(), PolicyActions.make(ActionSpec(), "rot6d"))[0]
    assert item["observation.state"].shape == (2, 1) and item["observation.state"][:, 0].tolist() == [0.25, 0.5]
    assert item["observation.wide"].shape == (2, 3) and item["action"].shape == (3, 10)
