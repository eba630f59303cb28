"""Validation of the episode data model on construction."""

from dataclasses import replace

import numpy as np
import pytest

from r2rdreamer.core.episode import CameraStream, RobotStream
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.frames import ArrayFrames, DepthFrames
from _helpers import make_episode


@pytest.fixture
def ep():
    return make_episode(frames=6)


def _cam(ep, **kw):
    cam = ep.cameras["front"]
    fields = dict(name=cam.name, rgb=cam.rgb, K=cam.K, T_world_cam=cam.T_world_cam, depth=cam.depth, masks=cam.masks)
    fields.update(kw)
    return CameraStream(**fields)


def test_valid_episode_properties(ep):
    cam = ep.cameras["front"]
    assert ep.num_frames == 6 and cam.image_size == (64, 48)
    assert cam.has_calibration and cam.is_static
    assert cam.T_world_cam.shape == (6, 4, 4)
    assert cam.depth[0].dtype == np.float32 and cam.mask(0).dtype == np.uint16


@pytest.mark.parametrize(
    "K,match",
    [(np.eye(2), "shape \\(3, 3\\)"), (np.diag([0.0, 50.0, 1.0]), "focal lengths must be positive"),
     (np.full((3, 3), np.nan), "non-finite")],
)
def test_bad_intrinsics(ep, K, match):
    with pytest.raises(InputError, match=match):
        _cam(ep, K=K)


def test_non_orthonormal_extrinsics(ep):
    T = ep.cameras["front"].T_world_cam[0].copy()
    T[:3, :3] *= 1.1
    with pytest.raises(InputError, match="T_world_cam.*not orthonormal"):
        _cam(ep, T_world_cam=T)
    T_ee = ep.robot.T_world_ee.copy()
    T_ee[3, 0, 1] += 0.2
    with pytest.raises(InputError, match=r"T_world_ee\[3\]"):
        RobotStream(ep.robot.description, ep.robot.joint_positions, T_ee, ep.robot.gripper)


def test_unequal_stream_lengths(ep):
    cam = ep.cameras["front"]
    short = ArrayFrames([cam.rgb[t] for t in range(5)])
    with pytest.raises(InputError, match="depth: has 6 frames but rgb has 5"):
        _cam(ep, rgb=short, T_world_cam=cam.T_world_cam[0])
    with pytest.raises(InputError, match="cameras.front: has 6 frames but the robot stream has 4"):
        robot = RobotStream(ep.robot.description, np.zeros((4, 0)), None, None)
        replace(ep, robot=robot, actions=np.zeros((4, 7)))


def test_empty_episode(ep):
    robot = RobotStream(ep.robot.description, np.zeros((0, 0)))
    with pytest.raises(InputError, match="empty"):
        replace(ep, robot=robot, actions=np.zeros((0, 7)))


def test_actions_must_match_spec(ep):
    with pytest.raises(InputError, match="actions: has 6 columns but action_spec lays out 7"):
        replace(ep, actions=np.zeros((6, 6)))


def test_gripper_outside_unit_range(ep):
    with pytest.raises(InputError, match="gripper"):
        RobotStream(ep.robot.description, ep.robot.joint_positions, None, np.full(6, 2.0))


def test_depth_nan_inf_negative_are_invalid_pixels():
    d = np.ones((2, 4, 5), np.float32)
    d[0, 0, 0], d[0, 0, 1], d[0, 0, 2] = np.nan, np.inf, -1.0
    frames = DepthFrames(ArrayFrames(d))
    out = frames[0]
    assert out.dtype == np.float32 and (out[0, :3] == 0).all() and (out[0, 3:] == 1).all()


def test_depth_all_invalid_frame_is_named():
    d = np.ones((3, 4, 5), np.float32)
    d[2] = np.nan
    frames = DepthFrames(ArrayFrames(d), "cameras.front.depth")
    frames[1]
    with pytest.raises(InputError, match="cameras.front.depth: depth frame 2 has no valid pixel"):
        frames[2]


def test_depth_in_millimetres_is_refused(ep):
    cam = ep.cameras["front"]
    mm = ArrayFrames(np.stack([cam.depth[t] * 1000.0 for t in range(6)]))
    with pytest.raises(InputError, match="millimetres"):
        replace(ep, cameras={"front": _cam(ep, depth=mm)})
    ints = ArrayFrames(np.stack([(cam.depth[t] * 1000).astype(np.uint16) for t in range(6)]))
    with pytest.raises(InputError, match="floating-point metres"):
        _cam(ep, depth=ints)


def test_object_ids_must_be_positive(ep):
    with pytest.raises(InputError, match="object ids"):
        replace(ep, object_names={0: "table"})


def test_millimetre_depth_names_the_camera_it_is_in(ep):
    """Every depth stream is checked, and the error names the one in millimetres, not the first."""
    cam = ep.cameras["front"]
    mm = ArrayFrames(np.stack([cam.depth[t] * 1000.0 for t in range(6)]))
    wrist = replace(_cam(ep, depth=mm), name="wrist")
    with pytest.raises(InputError, match=r"^cameras\.wrist\.depth: median depth .* millimetres"):
        replace(ep, cameras={"front": cam, "wrist": wrist})
