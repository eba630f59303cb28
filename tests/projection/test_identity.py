"""The identity check: lift a simulated source frame and project it back with no edit. The
control frame must equal the source RGB exactly on every pixel that is neither a hole nor
unhit (this catches intrinsics, axes, depth units and robot calibration errors all at once)."""

from _helpers import psnr

from r2rdreamer.projection.render import ROBOT, project_frame, render_environment
from _scene_frame import scene_frame

SIZE = (160, 120)


def test_lift_and_project_back_reproduces_the_source_frame():
    f = scene_frame("pot_food", SIZE)
    env = f.lifted.environment
    layer = render_environment(env.points, env.colors, f.K, f.T_world_cam, SIZE)
    frame = project_frame(f.objects, f.robot, layer, f.K, f.T_world_cam, SIZE)
    keep = ~frame.holes & (frame.label != -1)
    value = psnr(frame.rgb[keep], f.rgb[keep])
    hole_fraction = frame.holes.mean()
    print(f"identity: PSNR {value:.1f} dB on {keep.mean():.1%} of pixels, holes {hole_fraction:.1%}")
    assert keep.mean() > 0.75
    assert (frame.rgb[keep] == f.rgb[keep]).all()  # exact, not merely close
    assert hole_fraction < 0.1
    robot = f.lifted.robot_mask
    assert robot.sum() > 100 and (frame.label == ROBOT).sum() > 0.8 * robot.sum()
    for k in f.lifted.objects:
        assert ((frame.label == k) == (f.labels == k))[f.labels == k].mean() > 0.9
