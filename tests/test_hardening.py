"""Inputs a tired person or a script produces: impossible sizes and counts, hostile paths,
half-made folders. Each case exits 2 with one line, no traceback, and leaves the folders it was
pointed at exactly as they were (a fingerprint of every file before and after)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from _helpers import refused


def test_an_out_inside_the_source_is_refused(source, capfd):
    refused(capfd, "is inside the source dataset", "augment", source, "--out", source / "run", "--num", "1",
            "--quiet", watch=(source,))


def test_an_out_that_cannot_be_created_is_refused(source, tmp_path, capfd):
    refused(capfd, "cannot be created", "augment", source, "--out", "/proc/r2rdreamer/run", "--num", "1",
            "--quiet", watch=(source,))
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    refused(capfd, "cannot be created", "augment", source, "--out", blocker / "run", "--num", "1", "--quiet",
            watch=(source, tmp_path))
    refused(capfd, "is not a directory", "convert", source, blocker / "copy", watch=(source, tmp_path))


def test_an_output_size_beyond_any_camera_is_refused_before_any_scratch_file(source, tmp_path, capfd):
    out = tmp_path / "huge"
    refused(capfd, "beyond any camera (at most 8192 pixels a side)", "augment", source, "--out", out, "--num", "1",
            "--size", "100000x100000", "--quiet", watch=(source, tmp_path))


def test_a_demo_count_the_disk_cannot_hold_is_refused_with_the_estimate(source, tmp_path, capfd):
    line = refused(capfd, "GB free", "augment", source, "--out", tmp_path / "many", "--num", "1000000000",
                   "--quiet", watch=(source, tmp_path))
    assert "needs about" in line and "1000000000 demos" in line


def test_a_half_made_policy_run_is_refused(tmp_path, capfd):
    run = tmp_path / "run"
    (run / "policy").mkdir(parents=True)
    (run / "run.json").write_text("{}")
    refused(capfd, "a half-made policy run: policy/ has no config.json", "policy", "eval", run, watch=(tmp_path,))
    (run / "policy" / "config.json").write_text("{}")
    (run / "policy" / "model.safetensors").write_bytes(b"")
    refused(capfd, "run.json is not a policy run's", "policy", "eval", run, watch=(tmp_path,))


def test_a_folder_dataset_under_a_path_that_is_not_utf8_is_read(written, tmp_path):
    odd = tmp_path / os.fsdecode(b"caf\xe9")  # Latin-1, not UTF-8
    shutil.copytree(written["folder"], odd)
    done = subprocess.run([sys.executable, "-m", "r2rdreamer.cli", "inspect", os.fsencode(odd)],
                          capture_output=True, text=True, errors="replace")
    assert done.returncode == 0, (done.returncode, done.stderr[-1000:])  # not a crash in OpenCV's reader
    assert "episodes  2" in done.stdout and "depth: yes" in done.stdout, done.stdout


def test_library_warnings_stay_off_stderr_unless_asked_for(tmp_path):
    code = ("import warnings, sys\nfrom r2rdreamer.utils.library_warnings import quiet_library_warnings\n"
            "quiet_library_warnings()\n"
            "warnings.warn_explicit('old API', FutureWarning, 'import_utils.py', 1, module='peft.import_utils')\n"
            "warnings.warn_explicit('ours', UserWarning, 'x.py', 1, module='r2rdreamer.x')\n")
    quiet = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "old API" not in quiet.stderr and "ours" in quiet.stderr
    loud = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "R2RDREAMER_WARNINGS": "1"})
    assert "old API" in loud.stderr


@pytest.mark.parametrize("value, says", [("-3", "must be at least 1"), ("many", "invalid int value")])
def test_a_count_that_is_not_a_count_is_refused(source, tmp_path, capfd, value, says):
    refused(capfd, says, "augment", source, "--out", tmp_path / "x", "--num", value, "--quiet",
            watch=(source, tmp_path))


def _augment_args(source, out, num: int) -> list[str]:
    exe = Path(sys.executable).with_name("r2rdreamer")
    return [str(exe), "augment", str(source), "--out", str(out), "--num", str(num), "--seed", "3", "--quiet"]


def test_a_full_disk_mid_run_keeps_nothing_half_written_and_a_rerun_finishes(source, tmp_path):
    """The run's files may not grow past 1 MB (a file-size limit on the child process, the way a
    full disk fails a write): it stops with one line and exit 2, leaves no dataset, and the same
    command without the limit then writes exactly the requested episode."""
    import resource
    import signal

    from r2rdreamer.io import open_dataset

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))

    out = tmp_path / "run"
    full = subprocess.run(_augment_args(source, out, 1), capture_output=True, text=True, preexec_fn=limited)
    lines = [x for x in full.stderr.splitlines() if x.strip()]
    assert full.returncode == 2 and len(lines) == 1 and "the disk is full" in lines[0], full.stderr[-2000:]
    assert (out / ".staging" / "run.json").is_file(), "the limit struck before the run began"
    assert not (out / "dataset").exists()
    again = subprocess.run(_augment_args(source, out, 1), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr[-2000:]
    assert len(open_dataset(out / "dataset")) == 1
    assert not [p.name for p in out.glob(".*")]
