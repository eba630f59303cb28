"""The control video over a recorded demo: the identity edit reproduces the source, edits move
objects and the arm, and the options behave as documented."""

import numpy as np
from _helpers import psnr

from r2rdreamer.projection.render import ROBOT, ROBOT_UNSEEN, ProjectionConfig
from r2rdreamer.projection.video import ControlVideo, FrameEdit, facing, identity_edits
from r2rdreamer.scene.source import SourceScene


def test_identity_edit_reproduces_the_demo_with_fused_background(sim_demo):
    episode, panda = sim_demo
    source = SourceScene(episode, panda).prepare(stride=6)
    video = ControlVideo(source)
    cam = episode.cameras["front"]
    checked = 0
    for edit, frame in zip(identity_edits(source), video.frames(identity_edits(source))):
        if edit.t % 12:
            continue
        keep = ~frame.unknown
        value = psnr(frame.rgb[keep], cam.rgb[edit.t][keep])
        assert value >= 30.0, (edit.t, value)
        assert frame.holes.mean() < 0.1 and frame.unknown.mean() < 0.1, edit.t
        checked += 1
    assert checked >= 10


def test_a_moved_object_and_a_moved_arm_land_where_the_edit_puts_them(sim_demo):
    episode, panda = sim_demo
    source = SourceScene(episode, panda).prepare(stride=6)
    video = ControlVideo(source)
    t = 0
    src = source.frame(t)
    k = min(src.lifted.objects)
    shift = np.eye(4)
    shift[1, 3] = 0.08  # 8 cm along world y
    q = src.joint_positions.copy()
    q[0] += 0.3  # swing the arm about its base
    moved = video.frame(FrameEdit(t, q, src.gripper, {k: shift}))
    still = video.frame(next(identity_edits(source)))
    before, after = np.argwhere(still.label == k).mean(axis=0), np.argwhere(moved.label == k).mean(axis=0)
    assert np.linalg.norm(after - before) > 5  # pixels
    assert (moved.label == k).sum() > 0.5 * (still.label == k).sum()
    assert ((moved.label == ROBOT) != (still.label == ROBOT)).mean() > 0.01
    # the object's old place shows the fused table or is left to the completion model, never the object
    old = (still.label == k) & (moved.label != k) & ~moved.unknown
    assert old.any() and not (moved.label[old] == k).any()


def test_unseen_robot_samples_become_holes_when_asked(sim_demo):
    episode, panda = sim_demo
    source = SourceScene(episode, panda).prepare(stride=6)
    src = source.frame(0)
    q = src.joint_positions.copy()
    q[5] += 1.5  # turn the wrist to show sides the demo may never have shown
    edit = FrameEdit(0, q, src.gripper)
    material = ControlVideo(source).frame(edit)
    holes = ControlVideo(source, config=ProjectionConfig(unseen_robot="holes")).frame(edit)
    unseen = holes.label == ROBOT_UNSEEN
    assert not (material.label == ROBOT_UNSEEN).any()
    assert holes.holes[unseen].all() and (holes.rgb[unseen] == 0).all()
    if unseen.any():
        assert (material.label[unseen] == ROBOT).all()


def test_facing_keeps_samples_whose_normal_points_at_the_camera():
    points = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    normals = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    assert facing(points, normals, np.zeros(3)).tolist() == [True, False]


def test_background_without_depth_fills_only_pixels_nothing_hit():
    import pytest

    from r2rdreamer.geometry.zbuffer import splat
    from r2rdreamer.projection.video import add_far_background

    K = np.array([[10.0, 0, 4.5], [0, 10.0, 4.5], [0, 0, 1]])
    layer = splat(np.array([[0.05, 0.05, 1.0]]), K, (10, 10), np.array([[50, 50, 50]]))  # lands on (5, 5)
    far = np.ones((10, 10), bool)
    out = add_far_background(layer, far, np.full((10, 10, 3), 7, np.uint8))
    assert out.rgb[5, 5, 0] == 50 and out.depth[5, 5] == 1.0  # a measured point stays
    assert (out.rgb[0, 0] == 7).all() and np.isinf(out.depth[0, 0]) and out.hit.all()
    with pytest.raises(ValueError, match="unseen_robot"):
        ProjectionConfig(unseen_robot="grey")


def test_the_ablation_switches_drop_the_occlusion_holes_and_the_fused_background(sim_demo):
    episode, panda = sim_demo
    src = SourceScene(episode, panda).prepare(stride=6)
    t = 0
    k = min(src.frame(t).lifted.objects)
    shift = np.eye(4)
    shift[:2, 3] = 0.06, -0.04
    edit = FrameEdit(t, src.frame(t).joint_positions, src.frame(t).gripper, {k: shift})
    with_ops = ControlVideo(src).frame(edit)
    plain = ControlVideo(src, config=ProjectionConfig(occlusion=False)).frame(edit)
    assert (with_ops.holes & (with_ops.label != ROBOT_UNSEEN)).any()  # CamVis and the ring mark pixels
    assert not (plain.holes & (plain.label != ROBOT_UNSEEN)).any()  # a plain z-buffer marks none
    assert np.array_equal(plain.label, with_ops.label)
    unfused = SourceScene(episode, panda, fuse_environment=False).prepare(stride=6)
    assert ControlVideo(unfused).background_layer is None and ControlVideo(src).background_layer is not None
    # without fusion the object's old place shows nothing the source did not see at that frame
    assert ControlVideo(unfused).frame(edit).unknown.sum() > with_ops.unknown.sum()
