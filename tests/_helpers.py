"""Helpers shared by the tests (importable as ``_helpers``; see pytest ``pythonpath``)."""

from __future__ import annotations

import numpy as np

from r2rdreamer.core.episode import Episode
from r2rdreamer.io.synthetic import sample_episode

SIZE = (64, 48)
FRAMES = 12
# each simulator task's sub-goals (``Task.stages``), in the expert's order
TASK_STAGES = {
    "pot_food": ["onion in the pot", "pot on the stove"],
    "hang_cup": ["cup_a on a hook", "cup_b on a hook"],
    "build_bridge": ["a white box beside the other", "black_box on both white boxes"],
    "cover_object": ["cloth reaches the box top", "cloth covers the box"],
}


def make_episode(seed: int = 0, frames: int = FRAMES, episode_id: str | None = None) -> Episode:
    return sample_episode(num_frames=frames, size=SIZE, seed=seed, episode_id=episode_id or f"episode_{seed:06d}")


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def sim_pairs(episode: Episode, root, *options: str):
    """Write ``episode`` as a folder dataset under ``root`` and self-supervised completion pairs
    from it (``completion pairs`` with ``options``); returns the pair folder."""
    from r2rdreamer.cli import main
    from r2rdreamer.io import write_dataset

    write_dataset(iter([episode]), root / "src", "folder")
    assert main(["completion", "pairs", str(root / "src"), "--out", str(root / "pairs"), *options]) == 0
    return root / "pairs"


def tiny_depth_model(path):
    """Save a tiny random Depth Anything (transformers' classes) and its image processor to ``path``."""
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config, DPTImageProcessor

    backbone = Dinov2Config(hidden_size=32, num_hidden_layers=4, num_attention_heads=2, intermediate_size=64,
                            image_size=70, patch_size=14, out_features=["stage1", "stage2", "stage3", "stage4"],
                            reshape_hidden_states=False)
    DepthAnythingForDepthEstimation(DepthAnythingConfig(
        backbone_config=backbone, reassemble_hidden_size=32, neck_hidden_sizes=[16, 16, 16, 16], fusion_hidden_size=16,
        head_hidden_size=8, patch_size=14)).save_pretrained(path)
    DPTImageProcessor(size={"height": 70, "width": 70}, keep_aspect_ratio=True, ensure_multiple_of=14).save_pretrained(
        path)
    return path


def data_hashes(root) -> dict[str, str]:
    """SHA-256 of every parquet and mp4 file under ``root``, by relative path."""
    import hashlib
    from pathlib import Path

    root = Path(root)
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.suffix in (".parquet", ".mp4")}


def kill_at(argv: list[str], out, moment: str = "staged") -> None:
    """Start the augment command ``r2rdreamer ARGV`` (writing the run ``out``) as a process in a
    new process group and SIGKILL the group at ``moment``: ``staged`` once an episode is staged,
    ``merging`` once the final merge has begun. The run must not have finished, and no dataset
    may exist after the kill."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from r2rdreamer.augment.rundir import RunDir

    out = Path(out)
    reached = {"staged": lambda: bool(RunDir(out, {}).staged_ids()),
               "merging": lambda: any(out.glob(".dataset.partial-*"))}[moment]
    proc = subprocess.Popen([sys.executable, "-m", "r2rdreamer.cli", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 300
    while not reached() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, f"the run finished before it could be killed ({moment})"
    assert not (out / "dataset").exists()


def kill_then_resume(argv: list[str], out, moments: tuple[str, ...] = ("staged",)) -> None:
    """``kill_at`` each of ``moments`` in turn; then the same command runs to the end (in this
    process, which has its libraries imported already) and must leave no temporary file."""
    from pathlib import Path

    from r2rdreamer.cli import main

    for moment in moments:
        kill_at(argv, out, moment)
    assert main(list(argv)) == 0
    assert not [p.name for p in Path(out).glob(".*")], "a killed run's temporary files outlived the re-run"


def fingerprint(*roots) -> dict[str, str]:
    """SHA-256 of every file under ``roots`` (``dir`` for folders, ``absent`` for a missing root)."""
    import hashlib
    from pathlib import Path

    out = {}
    for root in map(Path, roots):
        if not root.exists():
            out[str(root)] = "absent"
        elif root.is_file():
            out[str(root)] = hashlib.sha256(root.read_bytes()).hexdigest()
        else:
            for p in sorted(root.rglob("*")):
                out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


def refused(capfd, says: str, *argv, watch=()) -> str:
    """Run the command line ``argv`` in-process: it must exit 2 with one line on stderr that
    contains ``says``, print no traceback, and leave every file under ``watch`` as it was.
    Returns the line."""
    from r2rdreamer.cli import main

    before = fingerprint(*watch)
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as done:  # argparse's own refusals
        rc = done.code
    _, err = capfd.readouterr()
    lines = [x for x in err.splitlines() if x.strip()]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, (rc, err)
    assert says in lines[0], lines[0]
    assert fingerprint(*watch) == before, "a refused command changed the files"
    return lines[0]
