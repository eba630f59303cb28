"""The occlusion operators on analytic scenes."""

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.geometry.camera import intrinsics_from_fovy, transform_points
from r2rdreamer.projection.occlusion import (
    backside_proxy,
    black_fill,
    camvis,
    camvis_self_holes,
    external_occlusion_ring,
    hidden_point_removal,
    self_occlusion_holes,
)

W, H = 96, 72
K = intrinsics_from_fovy(50.0, W, H)


def _sphere(n=4000, centre=(0.0, 0.0, 1.5), r=0.2, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.asarray(centre) + r * d, d


def test_hpr_keeps_the_hemisphere_facing_the_camera():
    p, normals = _sphere()
    visible = hidden_point_removal(p)
    facing = (normals * -p).sum(axis=1) > 0  # normal towards the eye at the origin
    assert (visible == facing).mean() > 0.93
    assert visible[facing].mean() > 0.9 and not visible[(normals[:, 2] > 0.5)].any()


def _box_face_points(n=40):
    """The face z = -0.05 of a 0.1 m cube centred at the origin (its face towards a camera at -z)."""
    g = np.linspace(-0.045, 0.045, n)
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, -0.05)], axis=1)


def test_rotated_box_face_becomes_holes_not_visible():
    """A box face seen by the source camera, turned away by a 180 degree edit, must be masked."""
    eye = np.array([0.0, 0.0, -1.0])  # source and target camera at z = -1 looking +z
    T_cam_world = np.eye(4)
    T_cam_world[2, 3] = 1.0
    face = _box_face_points()
    proxy = backside_proxy(face, eye, delta=0.01)
    for angle, expect_visible in ((0.0, True), (np.pi, False)):
        R = Rotation.from_euler("y", angle).as_matrix()
        edited, edited_proxy = face @ R.T, proxy @ R.T
        p_cam = transform_points(T_cam_world, edited)
        b_cam = transform_points(T_cam_world, edited_proxy)
        trusted = camvis(p_cam, b_cam, K, (W, H), radius=1)
        holes = self_occlusion_holes(p_cam, trusted, K, (W, H))
        if expect_visible:
            assert trusted.mean() > 0.9 and holes.sum() < 0.1 * (~holes).sum()
        else:
            assert trusted.mean() < 0.05
            footprint = self_occlusion_holes(p_cam, np.zeros(len(p_cam), bool), K, (W, H))
            assert holes.sum() == footprint.sum() > 50  # the whole footprint became holes


def test_sphere_behind_a_plane_is_camvis_only_where_proxies_do_not_cover_it():
    """Backside proxies in front of points hide them within the patch radius."""
    p, _ = _sphere()
    proxy_in_front = p.copy()
    proxy_in_front[:, 2] -= 0.3  # a proxy layer well in front of every point
    assert not camvis(p, proxy_in_front, K, (W, H), radius=1).any()
    proxy_behind = p.copy()
    proxy_behind[:, 2] += 0.3
    assert camvis(p, proxy_behind, K, (W, H), radius=1).sum() == hidden_point_removal(p).sum()


def test_external_ring_surrounds_the_polygon_in_proportion_to_its_size():
    small = np.zeros((H, W), bool)
    small[30:36, 40:46] = True
    big = np.zeros((H, W), bool)
    big[10:50, 20:70] = True
    ring_small, ring_big = external_occlusion_ring(small), external_occlusion_ring(big)
    assert not (ring_small & small).any() and not (ring_big & big).any()
    assert ring_big.sum() / big.sum() > 0.3 * ring_small.sum() / small.sum()
    assert ring_big.sum() > ring_small.sum()
    assert not external_occlusion_ring(np.zeros((H, W), bool)).any()


def test_black_fill():
    control = np.full((H, W, 3), 200, np.uint8)
    holes = np.zeros((H, W), bool)
    holes[:10] = True
    out = black_fill(control, holes)
    assert (out[:10] == 0).all() and (out[10:] == 200).all()


def test_compiled_camvis_self_holes_equal_the_operators_composed():
    rng = np.random.default_rng(3)
    p, _ = _sphere(n=3000, seed=1)
    R = Rotation.from_rotvec([0.0, 2.5, 0.4]).as_matrix()
    centre = np.array([0.0, 0.0, 1.5])
    b = backside_proxy(p, np.zeros(3), 0.01)
    p_rot, b_rot = (p - centre) @ R.T + centre, (b - centre) @ R.T + centre  # the edit, after the proxy
    p_rot += rng.normal(scale=0.002, size=p_rot.shape)
    for radius, splat_radius in ((2, 0), (1, 1), (0, 0)):
        composed = self_occlusion_holes(p_rot, camvis(p_rot, b_rot, K, (W, H), radius), K, (W, H), splat_radius)
        fused = camvis_self_holes(p_rot, b_rot, K, (W, H), radius, 2.0, splat_radius)
        assert composed.any()
        np.testing.assert_array_equal(fused, composed)


def test_an_obliquely_seen_flat_surface_is_trusted_and_still_masks_when_turned_away():
    """A table-top seen at a low angle: with a fixed 1 cm proxy offset the proxies of pixels a
    few steps away lie in front of the surface and CamVis distrusts most of it; the offset that
    allows for the slope across the CamVis patch keeps it, and a flipped copy is still masked."""
    eye = np.array([0.0, -1.0, 0.45])  # about 24 degrees above the plane z = 0
    g = np.linspace(-0.08, 0.08, 90)
    x, y = np.meshgrid(g, g)
    top = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    T_world_cam = np.eye(4)
    z = -eye / np.linalg.norm(eye)
    xa = np.cross(z, [0.0, 0.0, 1.0])
    xa /= np.linalg.norm(xa)
    T_world_cam[:3, :3] = np.stack([xa, np.cross(z, xa), z], axis=1)
    T_world_cam[:3, 3] = eye
    T_cam_world = np.linalg.inv(T_world_cam)
    p_cam = transform_points(T_cam_world, top)
    fx = float(K[0, 0])
    fixed = camvis_self_holes(p_cam, transform_points(T_cam_world, backside_proxy(top, eye, 0.01)), K, (W, H), 2)
    sloped = camvis_self_holes(p_cam, transform_points(T_cam_world, backside_proxy(top, eye, 0.01, 2, fx)), K, (W, H), 2)
    footprint = self_occlusion_holes(p_cam, np.zeros(len(p_cam), bool), K, (W, H)).sum()
    assert fixed.sum() > 0.3 * footprint  # the failure the slope term removes
    assert sloped.sum() < 0.03 * footprint
    # the same surface turned upside down about its centre shows its unseen side: all holes
    R = Rotation.from_euler("x", np.pi).as_matrix()
    flipped_p = transform_points(T_cam_world, top @ R.T + [0, 0, 0.001])
    flipped_b = transform_points(T_cam_world, backside_proxy(top, eye, 0.01, 2, fx) @ R.T + [0, 0, 0.001])
    holes = camvis_self_holes(flipped_p, flipped_b, K, (W, H), 2)
    assert holes.sum() > 0.5 * self_occlusion_holes(flipped_p, np.zeros(len(top), bool), K, (W, H)).sum()
