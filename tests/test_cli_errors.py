"""Every bad input gets exit code 2 and one line naming the file or field, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.io.folder import write_folder


def run_cli(capfd, *argv: str) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    return rc, out, err


def assert_bad_input(capfd, fragment: str, *argv: str) -> str:
    rc, _, err = run_cli(capfd, *argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    assert fragment in lines[0], lines[0]
    return lines[0]


def _truncate(path: Path, fraction: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


def _edit_episode_json(root: Path, edit) -> None:
    path = next(root.glob("*/episode.json"))
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


def test_missing_file(capfd, tmp_path):
    assert_bad_input(capfd, "no such file", "inspect", tmp_path / "nope")


def test_truncated_parquet(capfd, copy_of):
    root = copy_of("lerobot")
    _truncate(next((root / "data").rglob("*.parquet")))
    assert_bad_input(capfd, "cannot load LeRobot dataset", "inspect", root)


def test_truncated_mp4(capfd, copy_of):
    root = copy_of("lerobot")
    _truncate(next((root / "videos" / "observation.images.front").rglob("*.mp4")), 0.3)
    line = assert_bad_input(capfd, "cannot decode frames", "inspect", root)
    assert "file-000.mp4" in line


def test_truncated_hdf5(capfd, copy_of):
    path = copy_of("hdf5")
    _truncate(path, 0.3)
    assert_bad_input(capfd, "demo.hdf5", "inspect", path)


def test_depth_nan_inf_negative_are_invalid_pixels_not_errors(capfd, episodes, tmp_path):
    root = tmp_path / "f"
    write_folder(iter(episodes[:1]), root, depth_format="npy")
    f = next(root.rglob("depth/front/000004.npy"))
    d = np.load(f)
    d[:4, :] = np.nan
    d[4:8, :] = np.inf
    d[8:12, :] = -1.0
    np.save(f, d)
    rc, out, err = run_cli(capfd, "inspect", root)
    assert rc == 0, err
    assert "invalid px" in out


def test_depth_all_invalid_frame(capfd, episodes, tmp_path):
    root = tmp_path / "f"
    write_folder(iter(episodes[:1]), root, depth_format="npy")
    f = next(root.rglob("depth/front/000003.npy"))
    np.save(f, np.full(np.load(f).shape, np.nan, np.float32))
    assert_bad_input(capfd, "depth frame 3 has no valid pixel", "inspect", root)


@pytest.mark.parametrize(
    "edit,fragment",
    [
        (lambda d: d["cameras"]["front"].update(K=[[1, 0, 0], [0, 1, 0]]), "cameras.front.K: must have shape (3, 3)"),
        (lambda d: d["cameras"]["front"]["K"][0].__setitem__(0, 0.0), "focal lengths must be positive"),
        (lambda d: d["cameras"]["front"]["T_world_cam"][0].__setitem__(1, 0.5), "T_world_cam: rotation is not orthonormal"),
        (lambda d: d["objects"].update({"3": "ghost"}), "episode 0 (episode_000000): object_names: mask id 3 ('ghost') appears in no frame"),
        (lambda d: d["frames"].update(joint_positions=[]), "episode is empty"),
        (lambda d: d.pop("fps"), "fps: missing required key"),
    ],
    ids=["K-shape", "zero-focal", "non-orthonormal", "mask-id-unused", "empty-episode", "missing-fps"],
)
def test_bad_episode_json(capfd, copy_of, edit, fragment):
    root = copy_of("folder")
    _edit_episode_json(root, edit)
    line = assert_bad_input(capfd, fragment, "inspect", root)
    assert "episode.json" in line or "episode 0" in line


def test_unequal_stream_lengths(capfd, copy_of):
    root = copy_of("folder")
    sorted(root.glob("*/rgb/front/*.png"))[-1].unlink()
    assert_bad_input(capfd, "rgb has 11 frames but the episode has 12", "inspect", root)


def test_corrupt_png(capfd, copy_of):
    root = copy_of("folder")
    png = sorted(root.glob("*/rgb/front/*.png"))[5]
    png.write_bytes(b"not a png")
    assert_bad_input(capfd, "cannot decode image", "inspect", root)


def test_zero_episodes_hdf5(capfd, tmp_path):
    path = tmp_path / "empty.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("data")
    assert_bad_input(capfd, "zero episodes", "inspect", path)


def test_zero_episodes_lerobot(capfd, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "empty_lerobot"
    feats = {"observation.state": {"dtype": "float32", "shape": (2,), "names": None}}
    LeRobotDataset.create("local/empty", fps=10, features=feats, root=root, use_videos=False).finalize()
    assert_bad_input(capfd, "empty_lerobot", "inspect", root)


def test_zero_episodes_folder(capfd, tmp_path):
    (tmp_path / "ds" / "meta").mkdir(parents=True)
    assert_bad_input(capfd, "meta/info.json is missing", "inspect", tmp_path / "ds")


def test_bad_calibration_file(capfd, written, tmp_path):
    calib = tmp_path / "calib.yaml"
    calib.write_text("cameras:\n  front:\n    K: [[1, 2], [3, 4]]\n")
    assert_bad_input(capfd, "calib.yaml: cameras.front.K: must have shape (3, 3)", "inspect", written["lerobot"],
                     "--calibration", calib)
    calib.write_text("camras: {}\n")
    assert_bad_input(capfd, "unknown key 'camras'", "inspect", written["lerobot"], "--calibration", calib)


def test_convert_refuses_existing_output_and_leaves_it(capfd, written, tmp_path):
    dst = tmp_path / "out"
    dst.mkdir()
    (dst / "keep.txt").write_text("mine")
    assert_bad_input(capfd, "already exists", "convert", written["hdf5"], dst, "--format", "folder")
    assert (dst / "keep.txt").read_text() == "mine"


def test_failed_convert_leaves_no_partial_output(capfd, copy_of, tmp_path):
    root = copy_of("folder")
    sorted(root.glob("*/rgb/front/*.png"))[-1].write_bytes(b"garbage")  # last episode, last frame
    dst = tmp_path / "out.hdf5"
    assert_bad_input(capfd, "cannot decode image", "convert", root, dst)
    assert not dst.exists() and not list(tmp_path.glob(".out.hdf5*"))


def test_console_script_prints_one_line(tmp_path):
    """The installed ``r2rdreamer`` entry point, as a user runs it."""
    exe = Path(sys.executable).with_name("r2rdreamer")
    proc = subprocess.run([str(exe), "inspect", str(tmp_path / "missing")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr


def test_failed_lerobot_write_leaves_no_partial_output(capfd, copy_of, tmp_path):
    root = copy_of("folder")
    sorted(root.glob("*/rgb/front/*.png"))[-1].write_bytes(b"garbage")
    dst = tmp_path / "out_lerobot"
    assert_bad_input(capfd, "cannot decode image", "convert", root, dst, "--format", "lerobot")
    assert not dst.exists() and not list(tmp_path.glob(".out_lerobot*"))


def _calibration(path: Path, K: np.ndarray, size: tuple[int, ...]) -> Path:
    keys = "".join(f"    {k}: {v}\n" for k, v in zip(("width", "height"), size))
    path.write_text(f"cameras:\n  front:\n    K: {np.asarray(K).tolist()}\n{keys}")
    return path


def test_calibration_for_another_resolution_is_rescaled_or_refused(capfd, written, episodes, tmp_path):
    """A calibration's width / height are checked against the stream: a resize of it (same
    aspect ratio) gets ``K`` scaled, any other size exits 2 naming the field; a calibration
    without them applies as it is."""
    from r2rdreamer.geometry.camera import scaled_intrinsics
    from r2rdreamer.io import load_calibration, open_dataset

    cam = episodes[0].cameras["front"]
    w, h = cam.image_size
    K2 = scaled_intrinsics(cam.K, (w, h), (2 * w, 2 * h))  # the same camera calibrated at twice the size
    calib = _calibration(tmp_path / "calib.yaml", K2, (2 * w, 2 * h))
    got = open_dataset(written["lerobot"], calibration=load_calibration(calib)).episode(0).cameras["front"]
    np.testing.assert_allclose(got.K, cam.K, atol=1e-9)
    _calibration(calib, K2, ())
    got = open_dataset(written["lerobot"], calibration=load_calibration(calib)).episode(0).cameras["front"]
    np.testing.assert_allclose(got.K, K2)  # no size given: taken as the stream's
    _calibration(calib, K2, (2 * w, h))
    assert_bad_input(capfd, f"cameras.front.width: the calibration is for {2 * w}x{h} px but the stream is {w}x{h}",
                     "inspect", written["lerobot"], "--calibration", calib)
    _calibration(calib, K2, (w,))
    assert_bad_input(capfd, "cameras.front.height: width and height come together", "inspect", written["lerobot"],
                     "--calibration", calib)
    _calibration(calib, K2, (w, -3))
    assert_bad_input(capfd, "cameras.front.height: must be a positive integer", "inspect", written["lerobot"],
                     "--calibration", calib)


def test_an_internal_error_is_not_turned_into_bad_input(written, monkeypatch):
    """A bug (here: lerobot's loader failing an assertion) escapes the damaged-input handling
    and ``main``, instead of becoming exit 2 'input is corrupt'."""
    import lerobot.datasets.lerobot_dataset as lds

    def broken(*args, **kwargs):
        raise AssertionError("a bug, not a damaged file")

    monkeypatch.setattr(lds, "LeRobotDataset", broken)
    with pytest.raises(AssertionError, match="a bug"):
        main(["inspect", str(written["lerobot"])])


def test_console_script_exits_1_with_a_traceback_on_an_internal_error(written):
    code = ("import sys, r2rdreamer.commands.dataset as d\n"
            "def bug(*a, **k):\n    raise ZeroDivisionError('internal')\n"
            "d.summarize = bug\nfrom r2rdreamer.cli import main\nsys.exit(main(['inspect', sys.argv[1]]))\n")
    proc = subprocess.run([sys.executable, "-c", code, str(written["hdf5"])], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "ZeroDivisionError: internal" in proc.stderr
