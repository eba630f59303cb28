"""The output directory of an augment run, crash-safe and resumable.

Layout of ``DIR``::

    DIR/dataset/              the augmented dataset (LeRobot by default), written once, at the end
    DIR/previews/             <episode>.mp4 side-by-side previews, placements.png
    DIR/augment_report.json   requested / produced / attempts / rejections / seconds per stage
    DIR/.staging/             while running: run.json (what the run is) + one committed file per
                              finished augmented episode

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
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from r2rdreamer.episode import Episode
from r2rdreamer.errors import InputError
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.io.base import atomic_output

RUN_FILE = "run.json"


class RunDir:
    """``DIR`` of one augment run, identified by ``key`` (the arguments that define its output)."""

    def __init__(self, root: Path, key: dict[str, Any]) -> None:
        self.root, self.key = Path(root), json.loads(json.dumps(key, default=str))
        self.staging = self.root / ".staging"
        self.dataset = self.root / "dataset"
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
            return True
        if self.report.is_file() and self.dataset.exists():
            if json.loads(self.report.read_text()).get("run") != self.key:
                raise InputError("holds the output of an augment run with other arguments; use another --out or "
                                 "delete it", str(self.root))
            return False
        if self.root.exists() and any(self.root.iterdir()):
            raise InputError("exists, is not empty and holds no augment run; use another --out", str(self.root))
        self.staging.mkdir(parents=True, exist_ok=True)
        tmp = run_file.with_name(f".{RUN_FILE}.partial")
        tmp.write_text(json.dumps(self.key, indent=1))
        tmp.replace(run_file)
        return True

    def _staged_path(self, episode_id: str) -> Path:
        return self.staging / f"{episode_id}.hdf5"

    def staged(self, episode_id: str) -> bool:
        return self._staged_path(episode_id).is_file()

    def commit(self, episode: Episode) -> None:
        """Write one augmented episode to staging, whole or not at all."""
        write_dataset(iter([episode]), self._staged_path(episode.episode_id), "hdf5", overwrite=True)

    def staged_episodes(self, episode_ids: list[str]) -> Iterator[Episode]:
        for ep_id in episode_ids:
            yield open_dataset(self._staged_path(ep_id), "hdf5").episode(0)

    def finish(self, episode_ids: list[str], fmt: str, report: dict[str, Any]) -> int:
        """Assemble the dataset from the staged episodes (in order), write the report, and
        remove staging."""
        n = write_dataset(self.staged_episodes(episode_ids), self.dataset, fmt, overwrite=True) if episode_ids else 0
        with atomic_output(self.report, overwrite=True) as tmp:
            tmp.write_text(json.dumps({**report, "run": self.key}, indent=1))
        shutil.rmtree(self.staging, ignore_errors=True)
        return n
