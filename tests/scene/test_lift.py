"""Lifting over a recorded demo: fused environment and robot appearance across frames."""

import numpy as np
from _helpers import psnr

from r2rdreamer.projection.occlusion import backside_proxy
from r2rdreamer.projection.render import EditedObject, project_frame
from r2rdreamer.robot.appearance import RobotAppearance, observed_colors
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.scene.lift import FusedEnvironment, lift_frame, robot_mask
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demo
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS

SIZE = (160, 120)


def test_identity_over_a_demo_with_fused_background_and_video_coloured_robot():
    task = make_task("build_bridge")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], SIZE)
    rec = record_demo(env, task.sample_poses(np.random.default_rng(0)), "e", seed=0)
    ep = rec.episode
    cam = ep.cameras["front"]
    K, T = cam.K, cam.T_world_cam[0]
    desc = ep.robot.description
    panda = RobotModel(desc.urdf, desc.base_link, desc.ee_link, desc.joint_names)
    fused = FusedEnvironment(SIZE[1], SIZE[0])
    appearance = RobotAppearance(panda.samples.colors)
    frames = range(0, ep.num_frames, 12)
    lifted_frames = []
    for t in frames:  # first pass: fuse the background, learn the arm's colours
        rgb, depth, labels = cam.rgb[t], cam.depth[t], cam.mask(t)
        pts, _, _ = panda.surface_points(ep.robot.joint_positions[t], ep.robot.gripper[t])
        robot = robot_mask(pts, depth, K, T)
        lifted = lift_frame(rgb, depth, labels, K, T, robot)
        fused.update(rgb, depth, labels, robot)
        appearance.observe(pts, rgb, depth, K, T)
        lifted_frames.append((t, pts, lifted))
    background = fused.points(K, T)
    single = lifted_frames[len(lifted_frames) // 2][2].environment
    assert len(background) > len(single)  # fusing recovers background the arm hid
    assert appearance.seen.mean() > 0.3  # the camera saw a good part of the arm over the demo
    for t, pts, lifted in lifted_frames:
        # the arm as this frame saw it: samples it shows, in its colours (samples seen only in
        # other frames carry mean colours that shading makes approximate)
        colors, visible = observed_colors(pts, cam.rgb[t], cam.depth[t], K, T)
        objects = {k: EditedObject(s.points, s.colors, backside_proxy(s.points, T[:3, 3], 0.01))
                   for k, s in lifted.objects.items()}
        frame = project_frame(objects, pts[visible], colors[visible], background.points,
                              background.colors, K, T, SIZE)
        keep = ~frame.holes & (frame.label != -1)
        value = psnr(frame.rgb[keep], cam.rgb[t][keep])
        assert value >= 30.0, (t, value)
        assert frame.holes.mean() < 0.1
    rec.store.close()


def test_robot_appearance_means_observed_colours_and_falls_back_to_the_material():
    material = np.full((4, 3), 200, np.uint8)
    app = RobotAppearance(material)
    K = np.array([[10.0, 0, 4.5], [0, 10.0, 4.5], [0, 0, 1]])
    T = np.eye(4)
    pts = np.array([[0.0, 0.0, 1.0], [0.1, 0.1, 1.0], [0.0, 0.0, 2.0], [5.0, 5.0, 1.0]])  # 2: hidden, 3: off-image
    depth = np.ones((10, 10), np.float32)
    for value in (10, 30):
        app.observe(pts, np.full((10, 10, 3), value, np.uint8), depth, K, T)
    colors = app.colors()
    assert (colors[:2] == 20).all() and (colors[2:] == 200).all()
    assert app.seen.tolist() == [True, True, False, False]
    now = (np.full((4, 3), 99, np.uint8), np.array([True, False, False, False]))
    assert app.colors(now)[:, 0].tolist() == [99, 20, 200, 200]  # this frame's colour first
