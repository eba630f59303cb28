"""The LeRobot RGB videos' quality knob (``output.crf`` / ``write_lerobot(rgb_crf=)``)."""

import numpy as np

from _helpers import psnr
from r2rdreamer.cli import main
from r2rdreamer.io import open_dataset
from r2rdreamer.io.lerobot_writer import write_lerobot


def _rgb_bytes(root):
    return sum(p.stat().st_size for p in (root / "videos").rglob("*.mp4") if "observation.images" in str(p))


def test_a_lower_crf_writes_larger_truer_rgb_videos(episodes, tmp_path):
    ep = episodes[0]
    truth = np.asarray(ep.cameras["front"].rgb[2])
    sizes, scores = {}, {}
    for crf in (10, 50):
        out = tmp_path / f"crf{crf}"
        write_lerobot(iter([ep]), out, rgb_crf=crf)
        sizes[crf] = _rgb_bytes(out)
        scores[crf] = psnr(np.asarray(open_dataset(out).episode(0).cameras["front"].rgb[2]), truth)
    assert sizes[10] > sizes[50] and scores[10] > scores[50]


def test_a_crf_outside_av1s_range_is_refused_naming_the_field(source, tmp_path, capsys):
    cfg = tmp_path / "run.yaml"
    cfg.write_text("output:\n  crf: 80\n")
    out = tmp_path / "run"
    assert main(["augment", str(source), "--out", str(out), "--num", "1", "--config", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "crf must be in 0..63" in err and "output" in err and len(err.splitlines()) == 1 and not out.exists()
