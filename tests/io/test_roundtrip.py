"""Write -> read round trips per format: RGB, depth, masks, calibration, robot, actions, metadata."""

from __future__ import annotations

import numpy as np
import pytest
from _helpers import make_episode, psnr

from r2rdreamer.core.episode import CameraStream, Episode
from r2rdreamer.core.frames import ArrayFrames
from r2rdreamer.io import open_dataset, write_dataset

# Depth tolerance per format: LeRobot quantises linearly to 1 mm steps (max error 0.5 mm),
# folder PNGs store whole millimetres, HDF5 stores float32 metres.
DEPTH_TOL_M = {"lerobot": 0.5e-3 + 1e-6, "hdf5": 0.0, "folder": 0.5e-3 + 1e-6}
# LeRobot's default RGB encoder (AV1, crf 30, yuv420p) is lossy; on these 64x48 checkerboards
# it measures ~29 dB. HDF5 and folder PNGs are lossless.
MIN_RGB_PSNR = {"lerobot": 27.0, "hdf5": float("inf"), "folder": float("inf")}


def _compare(src: Episode, got: Episode, fmt: str) -> tuple[float, float]:
    """Assert ``got`` equals ``src`` within the format's codec; return (max depth error m, min RGB PSNR dB)."""
    assert got.episode_id == src.episode_id and got.task == src.task and got.fps == src.fps
    assert got.object_names == src.object_names and got.action_spec == src.action_spec
    assert got.provenance == src.provenance
    np.testing.assert_allclose(got.actions, src.actions, atol=1e-6)
    np.testing.assert_allclose(got.robot.T_world_ee, src.robot.T_world_ee, atol=1e-6)
    np.testing.assert_allclose(got.robot.gripper, src.robot.gripper)
    assert got.robot.joint_positions.shape == src.robot.joint_positions.shape
    depth_err, min_psnr = 0.0, float("inf")
    for name, cam in src.cameras.items():
        other = got.cameras[name]
        np.testing.assert_allclose(other.K, cam.K, atol=1e-12)
        np.testing.assert_allclose(other.T_world_cam, cam.T_world_cam, atol=1e-6)
        for t in range(src.num_frames):
            min_psnr = min(min_psnr, psnr(other.rgb[t], cam.rgb[t]))
            d_src, d_got = cam.depth[t], other.depth[t]
            assert ((d_src > 0) == (d_got > 0)).all(), "invalid pixels must stay invalid"
            depth_err = max(depth_err, float(np.abs(d_got - d_src).max()))
            np.testing.assert_array_equal(other.mask(t), cam.mask(t))
    assert min_psnr >= MIN_RGB_PSNR[fmt]
    return depth_err, min_psnr


@pytest.mark.parametrize("fmt", ["lerobot", "hdf5", "folder"])
def test_round_trip(fmt, written, episodes):
    reader = open_dataset(written[fmt])
    assert reader.format_name == fmt and len(reader) == len(episodes)
    results = [_compare(src, reader.episode(i), fmt) for i, src in enumerate(episodes)]
    err, rgb_psnr = max(r[0] for r in results), min(r[1] for r in results)
    print(f"{fmt}: max depth round-trip error {err * 1000:.3f} mm, min RGB PSNR {rgb_psnr:.1f} dB")
    assert err <= DEPTH_TOL_M[fmt]


def test_folder_npy_depth_is_lossless(tmp_path, episodes):
    from r2rdreamer.io.folder import write_folder

    write_folder(iter(episodes[:1]), tmp_path / "f", depth_format="npy")
    assert _compare(episodes[0], open_dataset(tmp_path / "f").episode(0), "hdf5")[0] == 0.0


def _moving_camera_episode() -> Episode:
    ep = make_episode(frames=6)
    cam = ep.cameras["front"]
    T = cam.T_world_cam.copy()
    T[:, 0, 3] += np.linspace(0.0, 0.05, len(T))  # camera slides along x
    moving = CameraStream(cam.name, ArrayFrames([cam.rgb[t] for t in range(6)]), cam.K, T, cam.depth, cam.masks)
    from dataclasses import replace

    return replace(ep, cameras={"front": moving})


@pytest.mark.parametrize("fmt,name", [("lerobot", "ds"), ("hdf5", "ds.hdf5"), ("folder", "ds")])
def test_moving_camera_poses_round_trip(tmp_path, fmt, name):
    ep = _moving_camera_episode()
    write_dataset(iter([ep]), tmp_path / name, fmt)
    got = open_dataset(tmp_path / name).episode(0).cameras["front"]
    assert not got.is_static
    np.testing.assert_allclose(got.T_world_cam, ep.cameras["front"].T_world_cam, atol=1e-6)
    np.testing.assert_allclose(got.K, ep.cameras["front"].K)


def test_per_episode_calibration_survives(tmp_path):
    """Two episodes recorded with different static camera poses keep their own poses."""
    from dataclasses import replace

    a = make_episode(0, frames=4)
    cam = a.cameras["front"]
    T = cam.T_world_cam[0].copy()
    T[1, 3] += 0.1
    b = replace(make_episode(1, frames=4), cameras={"front": CameraStream("front", cam.rgb, cam.K, T, cam.depth, cam.masks)})
    for fmt, name in (("lerobot", "ds"), ("hdf5", "ds.hdf5"), ("folder", "ds")):
        write_dataset(iter([a, b]), tmp_path / f"{fmt}_{name}", fmt)
        got = open_dataset(tmp_path / f"{fmt}_{name}").episode(1).cameras["front"]
        np.testing.assert_allclose(got.T_world_cam[0], T, atol=1e-9, err_msg=fmt)


def test_frames_are_lazy(written):
    """Reading an episode decodes nothing until a frame is asked for (streaming access)."""
    ep = open_dataset(written["lerobot"]).episode(0)
    rgb = ep.cameras["front"].rgb
    assert rgb._chunk is None
    rgb[5]
    assert rgb._chunk is not None and len(rgb._chunk) <= 16


@pytest.mark.parametrize("fmt,name", [("lerobot", "ds"), ("hdf5", "ds.hdf5"), ("folder", "ds")])
def test_every_frame_of_a_longer_episode_survives(tmp_path, fmt, name):
    """Encoders that buffer frames (B-frames, lookahead) must not drop an episode's tail."""
    from r2rdreamer.io.synthetic import sample_episode

    ep = sample_episode(num_frames=70, size=(32, 24))
    write_dataset(iter([ep]), tmp_path / name, fmt)
    got = open_dataset(tmp_path / name).episode(0)
    assert got.num_frames == 70
    src, dst = ep.cameras["front"], got.cameras["front"]
    for t in (0, 35, 66, 67, 68, 69):
        np.testing.assert_allclose(dst.depth[t], src.depth[t], atol=0.5e-3 + 1e-6)
        np.testing.assert_array_equal(dst.mask(t), src.mask(t))
