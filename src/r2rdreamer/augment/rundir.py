"""The output directory of an augment run, crash-safe and resumable.

Layout of ``DIR``::

    DIR/dataset/              the augmented dataset (LeRobot by default), written once, at the end
    DIR/control/              with output.save_control: the same episodes showing the control
                              video, with the unknown pixels as a lossless mask (``score`` reads
                              it); apart, so a policy trained on dataset/ sees camera inputs only
    DIR/previews/             <episode>.mp4 side-by-side previews, placements.png
    DIR/augment_report.json   requested / produced / attempts / rejections / seconds per stage
    DIR/.staging/             while running: run.json (what the run is) + one committed file per
                              finished augmented episode, jobs/<episode>.json per finished job
                              (its attempts, rejections, placement); scratch/ holds each
                              process's lifted-object cache and frame buffers (removed on resume
                              and at the end)

Each augmented episode is committed whole to ``.staging`` (written to a temporary name, then
renamed), so an interrupted run leaves only complete episodes there, and no dataset at all.
Re-running the same command finds them, skips their rendering, and finishes. The final
dataset is assembled from the staged episodes in order in one atomic write; ``.staging`` is
removed after it. A directory made by a different run (other source, seed, number or config)
is refused rather than mixed.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.files import write_text_whole
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.io.base import atomic_output
from r2rdreamer.io.lerobot_merge import merge_lerobot
from r2rdreamer.io.lerobot_writer import write_lerobot

RUN_FILE = "run.json"
CONTROL_DIR = "control"  # staged control episodes, beside the staged episodes


class RunDir:
    """``DIR`` of one augment run, identified by ``key`` (the arguments that define its output),
    writing a dataset in ``fmt`` (``lerobot``, ``lerobot-v2.1`` or ``hdf5``; a v2.1 run stages
    and merges v3.0 episodes and exports the merged dataset)."""

    def __init__(self, root: Path, key: dict[str, Any], fmt: str = "lerobot", crf: int | None = None) -> None:
        self.root, self.key, self.fmt = Path(root), json.loads(json.dumps(key, default=str)), fmt
        self.staged_fmt = "lerobot" if fmt.startswith("lerobot") else fmt
        self.crf = crf  # the staged LeRobot episodes' RGB quality (the merge copies their streams)
        self.staging = self.root / ".staging"
        self.scratch = self.staging / "scratch"  # per-process caches and frame buffers
        self.dataset = self.root / "dataset"
        self.control = self.root / "control"
        self.previews = self.root / "previews"
        self.report = self.root / "augment_report.json"

    def open(self) -> bool:
        """Check ``DIR`` and prepare staging. Returns False when the same run already finished."""
        if self.root.exists() and not self.root.is_dir():
            raise InputError("exists and is not a directory", str(self.root))
        run_file = self.staging / RUN_FILE
        if run_file.is_file():
            if json.loads(run_file.read_text()) != self.key:
                raise InputError("holds an unfinished augment run with other arguments (source, seed, number or "
                                 "config); use another --out or delete it", str(self.root))
            shutil.rmtree(self.scratch, ignore_errors=True)  # left by a killed run
            # what a killed worker was writing, and a killed merge's temporary or replaced outputs
            litter = [*self.staging.rglob(".*.partial-*"), *self.root.glob(".*.partial-*"), *self.root.glob(".*.old-*")]
            for partial in litter:
                shutil.rmtree(partial, ignore_errors=True) if partial.is_dir() else partial.unlink(missing_ok=True)
            return True
        if self.finished():
            return False
        if self.root.exists() and any(self.root.iterdir()):
            raise InputError("exists, is not empty and holds no augment run; use another --out", str(self.root))
        self.staging.mkdir(parents=True, exist_ok=True)
        write_text_whole(run_file, json.dumps(self.key, indent=1))
        return True

    def finished(self) -> bool:
        """Whether ``DIR`` holds this run, finished (read only; ``InputError`` where it holds a
        finished run of other arguments)."""
        if (self.staging / RUN_FILE).is_file() or not self.report.is_file():
            return False
        if not (self.dataset.exists() or self.finished_report().get("produced") == 0):
            return False
        if self.finished_report().get("run") != self.key:
            raise InputError("holds the output of an augment run with other arguments; use another --out or "
                             "delete it", str(self.root))
        return True

    def finished_report(self) -> dict[str, Any]:
        """The report of the finished run at ``DIR`` ({} when there is none)."""
        return json.loads(self.report.read_text()) if self.report.is_file() else {}

    def _staged_path(self, episode_id: str, control: bool = False) -> Path:
        # a LeRobot run stages 1-episode LeRobot datasets: encoded by the worker that rendered
        # them, merged at the end without re-encoding
        root = self.staging / CONTROL_DIR if control else self.staging
        return root / (episode_id if self.staged_fmt == "lerobot" else f"{episode_id}.hdf5")

    def record(self, job_id: str, result: dict[str, Any]) -> None:
        """Record a finished job's result (written whole)."""
        path = self.staging / "jobs" / f"{job_id}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_whole(path, json.dumps(result))

    def recorded(self, job_id: str) -> dict[str, Any] | None:
        """A finished job's result, or None when the job has not finished."""
        path = self.staging / "jobs" / f"{job_id}.json"
        return json.loads(path.read_text()) if path.is_file() else None

    def staged_ids(self) -> list[str]:
        """The episodes committed to staging so far, sorted."""
        if not self.staging.is_dir():
            return []
        names = [p.name for p in self.staging.iterdir() if not p.name.startswith(".")
                 and p.name not in (RUN_FILE, "jobs", CONTROL_DIR, self.scratch.name)]
        return sorted(n.removesuffix(".hdf5") for n in names)

    def commit(self, episode: Episode, control: Episode | None = None) -> None:
        """Write one augmented episode (and its control episode) to staging, whole or not at
        all (in the worker that made it: the workers already use the cores, so lerobot starts
        no encoder processes). The control episode goes first: a staged episode is a done one."""
        for ep, is_control in ((control, True), (episode, False)):
            if ep is None:
                continue
            path = self._staged_path(ep.episode_id, is_control)
            path.parent.mkdir(parents=True, exist_ok=True)
            if self.staged_fmt == "lerobot":
                write_lerobot(iter([ep]), path, overwrite=True, parallel_encoding=False, rgb_crf=self.crf)
            else:
                write_dataset(iter([ep]), path, self.staged_fmt, overwrite=True)

    def finish(self, episode_ids: list[str], report: dict[str, Any]) -> int:
        """Assemble the dataset from the staged episodes (in order), write the report (its
        ``seconds`` gain ``assemble``), and remove staging."""
        t0 = time.perf_counter()
        with_control = bool(episode_ids) and self._staged_path(episode_ids[0], True).exists()
        if with_control:  # v3.0 (or HDF5) always: it holds the hole masks, which v2.1 cannot
            self._assemble([self._staged_path(e, True) for e in episode_ids], self.control, self.staged_fmt)
        n = self._assemble([self._staged_path(e) for e in episode_ids], self.dataset, self.fmt)
        seconds = {**report.get("seconds", {}), "assemble": time.perf_counter() - t0}
        with atomic_output(self.report, overwrite=True) as tmp:
            tmp.write_text(json.dumps({**report, "seconds": seconds, "run": self.key}, indent=1))
        shutil.rmtree(self.staging, ignore_errors=True)
        return n

    def _assemble(self, staged: list[Path], out: Path, fmt: str) -> int:
        if not staged:
            return 0
        if fmt == "lerobot":
            return merge_lerobot(staged, out, overwrite=True)
        if fmt == "lerobot-v2.1":
            from r2rdreamer.io.lerobot_v21 import export_v21

            merged = self.staging / ".merged-v30"  # hidden: never taken for a staged episode
            merge_lerobot(staged, merged, overwrite=True)
            return export_v21(merged, out, overwrite=True)
        return write_dataset((open_dataset(p, "hdf5").episode(0) for p in staged), out, fmt, overwrite=True)
