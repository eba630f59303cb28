"""Training the controlled model on pairs (a few steps of a shrunken small-cpu preset): the
CLI path, checkpoints, resuming to the same losses, and the loss curve."""

import json

import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.completion.wan.checkpoint import load
from r2rdreamer.completion.wan.train import TrainConfig, train
from r2rdreamer.io import write_dataset
from _helpers import sim_pairs

SMALL = {"num_layers": 1, "num_attention_heads": 2, "attention_head_dim": 16, "ffn_dim": 32}


@pytest.fixture(scope="module")
def pairs(sim_demo, tmp_path_factory):
    return sim_pairs(sim_demo[0], tmp_path_factory.mktemp("pairs"), "--num", "6", "--frames", "5", "--size",
                     "32x24", "--previews", "1")


def test_training_saves_checkpoints_and_resumes_to_the_same_losses(pairs, tmp_path):
    base = dict(pairs=str(pairs), preset="small-cpu", overrides=SMALL, batch=2, save_every=2)
    whole = train(TrainConfig(**base, out=str(tmp_path / "whole"), steps=4), log=lambda *_: None)
    assert whole.step == 4
    train(TrainConfig(**base, out=str(tmp_path / "split"), steps=2), log=lambda *_: None)
    resumed = train(TrainConfig(**base, out=str(tmp_path / "split"), steps=4), log=lambda *_: None)
    assert resumed.step == 4
    losses = [[json.loads(line)["loss"] for line in (tmp_path / d / "log.jsonl").read_text().splitlines()]
              for d in ("whole", "split")]
    assert len(losses[0]) == 4 and all(np.isfinite(losses[0]))
    np.testing.assert_allclose(losses[1], losses[0], rtol=1e-5)
    assert (tmp_path / "whole" / "loss.png").stat().st_size > 0
    trained = load(tmp_path / "whole" / "checkpoint")
    assert trained.step == 4 and trained.trained_size == (32, 24)  # the pairs' [width, height]


def test_train_command_and_bad_inputs(pairs, tmp_path, capsys):
    cfg = tmp_path / "train.yaml"
    cfg.write_text(f"pairs: {pairs}\npreset: small-cpu\noverrides: {json.dumps(SMALL)}\nsave_every: 1\n")
    assert main(["completion", "train", "--config", str(cfg), "--out", str(tmp_path / "run"), "--steps", "1"]) == 0
    assert (tmp_path / "run" / "checkpoint" / "weights.safetensors").is_file()
    cfg.write_text("pairs: x\nlr_rate: 1\n")
    assert main(["completion", "train", "--config", str(cfg), "--out", str(tmp_path / "bad")]) == 2
    assert "unknown key 'lr_rate'" in capsys.readouterr().err
    assert main(["completion", "train", "--pairs", str(tmp_path), "--out", str(tmp_path / "bad")]) == 2
    assert "not a pair folder" in capsys.readouterr().err


def test_pairs_command_refuses_bad_inputs(pairs, sim_demo, tmp_path, capsys):
    import dataclasses

    src = pairs.parent / "src"
    assert main(["completion", "pairs", str(src), "--out", str(pairs)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["completion", "pairs", str(src), "--out", str(tmp_path / "p"), "--frames", "6"]) == 2
    assert "--frames: must be 1 + 4k" in capsys.readouterr().err
    episode, _ = sim_demo
    cam = episode.cameras["front"]
    write_dataset(iter([dataclasses.replace(episode, cameras={"front": dataclasses.replace(cam, masks=None)},
                                            object_names={})]), tmp_path / "nomask", "folder")
    assert main(["completion", "pairs", str(tmp_path / "nomask"), "--out", str(tmp_path / "p")]) == 2
    assert "needs depth and object masks" in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


def test_the_cost_benchmark_refuses_a_size_the_dit_cannot_patch_in_one_line():
    """benchmarks/completion_cost.py: a size off the DiT's 8 px grid, or not WxH, exits 2 naming
    --sizes, before any model is built or timed."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for size, why in [("64x48,65x48", "65x48 is not a multiple of 8 px"), ("64x", "expected WIDTHxHEIGHT")]:
        done = subprocess.run([sys.executable, str(root / "benchmarks" / "completion_cost.py"), "--sizes", size],
                              capture_output=True, text=True, cwd=root, timeout=120)
        assert done.returncode == 2, done.stderr
        assert done.stdout == ""  # nothing measured
        last = [line for line in done.stderr.splitlines() if line.startswith("error:")]
        assert len(last) == 1 and last[0].startswith("error: --sizes: ") and why in last[0]
