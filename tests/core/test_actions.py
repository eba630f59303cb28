import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.errors import InputError


def _poses(n: int = 20, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = rng.uniform(-1, 1, (n, 3))
    return T


@pytest.mark.parametrize("rotation,dim", [("axis_angle", 7), ("quat_xyzw", 8), ("rot6d", 10)])
def test_encode_decode_round_trip(rotation, dim):
    spec = ActionSpec(rotation=rotation)
    T = _poses()
    grip = np.linspace(0, 1, len(T))
    actions = spec.encode(T, grip)
    assert actions.shape == (len(T), dim) == (len(T), spec.size)
    T2, grip2 = spec.decode(actions)
    np.testing.assert_allclose(T2, T, atol=1e-9)
    np.testing.assert_allclose(grip2, grip)


def test_names_and_dict_round_trip():
    spec = ActionSpec(kind="joint_position", joint_names=("j1", "j2"), gripper=True)
    assert spec.names == ("j1", "j2", "gripper")
    assert ActionSpec.from_dict(spec.to_dict()) == spec


def test_bad_specs_name_the_field():
    with pytest.raises(InputError, match="action_spec.kind"):
        ActionSpec(kind="delta")
    with pytest.raises(InputError, match="unknown key 'rotaton'"):
        ActionSpec.from_dict({"rotaton": "axis_angle"})
    with pytest.raises(InputError, match="joint_names"):
        ActionSpec(kind="joint_position")


def test_gripper_closed_is_one_rule_at_or_above_the_threshold():
    from r2rdreamer.core.actions import GRIPPER_CLOSED, gripper_closed

    assert bool(gripper_closed(GRIPPER_CLOSED)) and not bool(gripper_closed(np.nextafter(GRIPPER_CLOSED, 0.0)))
    assert gripper_closed(np.array([0.0, 0.49, 0.5, 1.0])).tolist() == [False, False, True, True]
