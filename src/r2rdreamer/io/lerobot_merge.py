"""Merging LeRobot datasets written apart (one per worker or per episode) into one, without
re-encoding: lerobot's ``aggregate_datasets`` copies the video streams and rewrites the
tables, and the sidecars' per-episode entries are concatenated in the same order."""

from __future__ import annotations

import json
from pathlib import Path

from r2rdreamer.core.errors import InputError
from r2rdreamer.io.base import atomic_output, captured_native_stderr
from r2rdreamer.io.lerobot import SIDECAR, quiet_lerobot


def merge_lerobot(parts: list[Path], dst: Path, overwrite: bool = False, repo_id: str | None = None) -> int:
    """Write the episodes of the LeRobot datasets ``parts``, in order, as one dataset at ``dst``
    (all parts need the same features and fps). Returns the number of episodes."""
    from lerobot.datasets.aggregate import aggregate_datasets

    if not parts:
        raise InputError("no episodes to write", str(dst))
    quiet_lerobot()
    sidecars = [json.loads((Path(p) / SIDECAR).read_text()) for p in parts]
    with atomic_output(Path(dst), overwrite) as tmp:
        with captured_native_stderr():
            aggregate_datasets([f"local/{Path(p).name}" for p in parts], repo_id or f"local/{Path(dst).name}",
                               roots=[Path(p) for p in parts], aggr_root=tmp)
        merged = sidecars[0]
        layout = merged["lerobot"]
        layout["episodes"] = [e for s in sidecars for e in s["lerobot"]["episodes"]]
        (tmp / SIDECAR).write_text(json.dumps(merged, indent=1))
    return len(layout["episodes"])
