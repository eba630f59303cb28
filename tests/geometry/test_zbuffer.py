import numpy as np

from r2rdreamer.geometry.camera import depth_to_points, intrinsics_from_fovy
from r2rdreamer.geometry.zbuffer import disc_offsets, splat

W, H = 64, 48
K = intrinsics_from_fovy(45.0, W, H)


def _plane(z: float, step: int = 1):
    depth = np.zeros((H, W), np.float32)
    depth[::step, ::step] = z
    pts, flat = depth_to_points(depth, K)
    return pts, flat


def test_lift_and_splat_back_is_the_identity():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 2.0, (H, W)).astype(np.float32)
    depth[rng.random((H, W)) < 0.1] = 0.0
    pts, flat = depth_to_points(depth, K)
    colors = rng.integers(0, 256, (len(pts), 3)).astype(np.uint8)
    out = splat(pts, K, (W, H), colors, labels=np.arange(len(pts)))
    np.testing.assert_array_equal(out.hit.reshape(-1), depth.reshape(-1) > 0)
    np.testing.assert_allclose(out.depth, depth, atol=1e-6)
    assert (out.index.reshape(-1)[flat] == np.arange(len(pts))).all()
    np.testing.assert_array_equal(out.rgb.reshape(-1, 3)[flat], colors)


def test_nearest_point_wins_and_carries_its_label():
    far, _ = _plane(2.0)
    near, _ = _plane(1.0)
    near = near[near[:, 0] < 0]  # left half only
    pts = np.concatenate([far, near])
    labels = np.r_[np.full(len(far), 7), np.full(len(near), 3)]
    out = splat(pts, K, (W, H), labels=labels)
    assert (out.label[:, :20] == 3).all() and (out.label[:, -20:] == 7).all()
    assert np.allclose(out.depth[:, :20], 1.0) and np.allclose(out.depth[:, -20:], 2.0)
    # order of the input does not matter
    out2 = splat(pts[::-1], K, (W, H), labels=labels[::-1])
    np.testing.assert_array_equal(out2.label, out.label)


def test_splat_radius_closes_a_sparse_cloud():
    sparse, _ = _plane(1.0, step=2)
    assert splat(sparse, K, (W, H)).hit.mean() < 0.3
    assert splat(sparse, K, (W, H), radius=1).hit[1:-1, 1:-1].all()
    assert len(disc_offsets(0)) == 1 and len(disc_offsets(1)) == 9 and len(disc_offsets(2)) == 21


def test_points_behind_the_camera_or_outside_the_image_are_ignored():
    pts = np.array([[0.0, 0.0, -1.0], [10.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    out = splat(pts, K, (W, H), labels=np.array([1, 2, 3]))
    assert out.hit.sum() == 1 and out.label[out.hit][0] == 3
