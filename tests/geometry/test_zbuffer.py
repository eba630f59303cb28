import numpy as np
import pytest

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


def test_rendering_over_a_layer_equals_rendering_everything_at_once():
    rng = np.random.default_rng(1)
    a = np.column_stack([rng.uniform(-0.5, 0.5, (500, 2)), rng.uniform(1.0, 2.0, 500)])
    b = np.column_stack([rng.uniform(-0.5, 0.5, (300, 2)), rng.uniform(1.0, 2.0, 300)])
    ca, cb = rng.integers(0, 255, (500, 3)), rng.integers(0, 255, (300, 3))
    T = np.eye(4)
    T[:3, 3] = [0.05, -0.02, 0.1]  # points given in another frame, moved inside the z-buffer
    for radius in (0, 1):
        both = splat(np.concatenate([a, b]) + T[:3, 3], K, (W, H), np.concatenate([ca, cb]),
                     np.r_[np.zeros(500), np.ones(300)], radius=radius)
        layer = splat(a, K, (W, H), ca, np.zeros(500), radius=radius, T_cam_points=T)
        top = splat(b, K, (W, H), cb, np.ones(300), radius=radius, T_cam_points=T, over=layer)
        np.testing.assert_array_equal(top.rgb, both.rgb)
        np.testing.assert_array_equal(top.label, both.label)
        np.testing.assert_allclose(top.depth, both.depth, atol=1e-6)


def test_sample_spacing_closes_sparse_surfaces_near_the_camera_only():
    rng = np.random.default_rng(2)
    near = np.column_stack([rng.uniform(-0.1, 0.1, (400, 2)), np.full(400, 0.5)])  # ~1 cm apart
    far = near * [1, 1, 8]  # the same samples 4 m away
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    half = 0.1 * K[0, 0] / 0.5 - 1  # the square the near surface covers, less a pixel of border
    square = (np.abs(u - K[0, 2]) < half) & (np.abs(v - K[1, 2]) < half)
    for pts, expect_closed in ((near, True), (far, False)):
        plain = splat(pts, K, (W, H)).hit
        spaced = splat(pts, K, (W, H), spacing=0.01).hit
        assert spaced.sum() >= plain.sum()
        if expect_closed:
            assert plain[square].mean() < 0.6 and spaced[square].mean() > 0.97
        else:  # far away the samples are denser than pixels: no disc grows
            np.testing.assert_array_equal(spaced, plain)


def test_each_point_covers_in_the_target_what_its_source_pixel_covered():
    """A surface lifted from a camera's pixels (one point per pixel) and seen again from twice
    as close: one pixel per point leaves three in four pixels empty; each point's own footprint
    (its source pixel's size, source depth / focal) closes it without growing the silhouette
    past a pixel, and seen from where it was lifted it renders exactly as one pixel per point."""
    f, z_src = K[0, 0], 2.0
    u, v = np.meshgrid(np.arange(20, 60), np.arange(15, 45))
    src = np.column_stack([(u.ravel() - K[0, 2]) / f * z_src, (v.ravel() - K[1, 2]) / f * z_src,
                           np.full(u.size, z_src)])
    spacing = src[:, 2] / f
    colors = np.random.default_rng(3).integers(0, 255, (len(src), 3))
    same = splat(src, K, (W, H), colors, spacing=spacing)
    plain = splat(src, K, (W, H), colors)
    np.testing.assert_array_equal(same.rgb, plain.rgb)
    np.testing.assert_array_equal(same.hit, plain.hit)
    closer = src * [1, 1, 0.5]  # the surface moved to half the distance
    ideal = splat(closer, K, (W, H), radius=1).hit  # a disc at every point: the silhouette + 1 px
    dense = splat(closer, K, (W, H), spacing=spacing).hit
    sparse = splat(closer, K, (W, H)).hit
    inside = _eroded(dense)
    assert sparse[inside].mean() < 0.35 and dense[inside].mean() == 1.0
    assert dense.sum() <= ideal.sum() and dense.sum() >= 0.95 * ideal.sum()
    with pytest.raises(ValueError, match="spacing"):
        splat(src, K, (W, H), spacing=np.ones(3))


def _eroded(mask: np.ndarray) -> np.ndarray:
    """``mask`` eroded by one pixel (4-neighbourhood)."""
    out = mask.copy()
    out[1:] &= mask[:-1]
    out[:-1] &= mask[1:]
    out[:, 1:] &= mask[:, :-1]
    out[:, :-1] &= mask[:, 1:]
    return out
