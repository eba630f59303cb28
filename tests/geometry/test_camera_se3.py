import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from r2rdreamer.geometry.camera import (depth_to_points, intrinsics_from_fovy, look_at, project, scaled_intrinsics,
                                        transform_points, unproject)
from r2rdreamer.geometry.se3 import check_transforms, interpolate, invert, matrix_from_rot6d, rot6d_from_matrix

K = intrinsics_from_fovy(45.0, 64, 48)


def test_project_unproject_round_trip():
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(-1, 1, (100, 2)), rng.uniform(0.2, 3.0, 100)]
    np.testing.assert_allclose(unproject(K, project(K, p), p[:, 2]), p, atol=1e-12)


def test_principal_point_is_the_image_centre_in_pixel_centre_coordinates():
    assert K[0, 2] == 31.5 and K[1, 2] == 23.5
    np.testing.assert_allclose(project(K, np.array([0.0, 0.0, 1.0])), [31.5, 23.5])


def test_scaled_intrinsics_map_a_point_to_the_same_place_in_the_resized_image():
    p = np.array([[0.1, -0.05, 1.3], [0.0, 0.0, 1.0]])
    K2 = scaled_intrinsics(K, (64, 48), (40, 40))  # anisotropic, as a square policy image
    uv, uv2 = project(K, p), project(K2, p)
    # continuous image coordinates ((u + 0.5) / width) agree; the image centre stays the centre
    np.testing.assert_allclose((uv2 + 0.5) / [40, 40], (uv + 0.5) / [64, 48], atol=1e-12)
    assert K2[0, 2] == 19.5 and K2[1, 2] == 19.5
    np.testing.assert_array_equal(scaled_intrinsics(K, (64, 48), (64, 48)), K)


def test_depth_to_points_lifts_every_valid_pixel_in_the_world_frame():
    depth = np.full((48, 64), 2.0, np.float32)
    depth[0, :5] = 0.0
    T = look_at(np.array([1.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0]))
    pts, flat = depth_to_points(depth, K, T)
    assert pts.shape == (48 * 64 - 5, 3) and flat[0] == 5
    p_cam = transform_points(invert(T), pts)
    np.testing.assert_allclose(p_cam[:, 2], 2.0)
    uv = project(K, p_cam)
    np.testing.assert_allclose(uv[:, 1] * 64 + uv[:, 0], flat, atol=1e-9)
    with pytest.raises(ValueError):
        depth_to_points(depth[None], K)


def test_invert_compose_interpolate_rot6d():
    rng = np.random.default_rng(1)
    T = np.tile(np.eye(4), (10, 1, 1))
    T[:, :3, :3] = Rotation.random(10, random_state=2).as_matrix()
    T[:, :3, 3] = rng.normal(size=(10, 3))
    np.testing.assert_allclose(invert(T) @ T, np.tile(np.eye(4), (10, 1, 1)), atol=1e-12)
    mid = interpolate(T[0], T[1], np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(mid[0], T[0], atol=1e-12)
    np.testing.assert_allclose(mid[2], T[1], atol=1e-12)
    check_transforms(mid, "interpolated")
    angle_a = Rotation.from_matrix(mid[1, :3, :3] @ T[0, :3, :3].T).magnitude()
    angle_b = Rotation.from_matrix(T[1, :3, :3] @ mid[1, :3, :3].T).magnitude()
    assert abs(angle_a - angle_b) < 1e-9  # slerp: halfway in angle
    np.testing.assert_allclose(matrix_from_rot6d(rot6d_from_matrix(T[:, :3, :3])), T[:, :3, :3], atol=1e-12)
