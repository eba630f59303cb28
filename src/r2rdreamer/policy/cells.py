"""One finished cell of a policy protocol (e.g. Table 1), as a small file that is committed.

Training a cell takes an hour on a CPU and its checkpoint stays out of version control, so what
a table is built from must survive a new machine: per trial outcomes, the training budget
(steps, epochs, final loss), wall time, the device, the exact commands and seeds. A protocol
skips a cell whose summary exists and rebuilds its table and plots from the summaries alone.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from r2rdreamer.core.mapping import from_mapping, to_mapping
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.files import write_text_whole

TRIAL_KEYS = ("index", "success", "reason", "steps", "moved", "lifted", "stages", "first_close", "grasp_error_m",
              "grasp_offset_m")


def trial_outcomes(report: dict[str, Any]) -> tuple[dict[str, Any], ...]:
    """A ``policy eval`` report's per-trial outcomes, only the ``TRIAL_KEYS`` a table needs."""
    return tuple({k: t.get(k) for k in TRIAL_KEYS} for t in report["per_trial"])


@dataclass(frozen=True)
class CellSummary:
    """Attributes:
        task, cell: the sim task and the cell's name (``1``, ``1+aug``, ``5`` ...).
        trials, successes: held-out trials and full successes (the headline).
        outcomes: per trial ``{index, success, reason, steps, moved, lifted, stages, first_close,
            grasp_error_m, grasp_offset_m}`` (None in summaries written before eval recorded them;
            ``first_close``: where the gripper first closed, world metres, so with the offset the
            expert's first grasp can be read back).
        steps, epochs, final_loss: the training budget and its result (loss: mean of the last
            tenth of the steps).
        seconds, train_seconds: wall time of the cell, and of its data + training part.
        device: where it trained (``cpu``, ``cuda``, and the card when known).
        commands: the exact commands that made it; seeds: every seed they used by name.
        finished: when (``YYYY-MM-DD HH:MM``).
        extra: anything else the protocol records (coverage, augmented count, ladder checks).
    """

    task: str
    cell: str
    trials: int
    successes: int
    outcomes: tuple[dict[str, Any], ...]
    steps: int
    epochs: float
    final_loss: float
    seconds: float
    train_seconds: float
    device: str
    commands: tuple[str, ...]
    seeds: dict[str, int]
    finished: str
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.trials != len(self.outcomes):
            raise ValueError(f"trials is {self.trials} but there are {len(self.outcomes)} outcomes")
        if self.successes != sum(bool(t.get("success")) for t in self.outcomes):
            raise ValueError(f"successes is {self.successes} but {sum(bool(t.get('success')) for t in self.outcomes)} "
                             f"outcomes succeed")

    @classmethod
    def from_eval(cls, task: str, cell: str, report: dict[str, Any], run: dict[str, Any], **kwargs: Any) -> "CellSummary":
        """A summary from a ``policy eval`` report and the ``policy train`` run's ``run.json``."""
        outcomes = trial_outcomes(report)
        return cls(task, cell, len(outcomes), sum(bool(t["success"]) for t in outcomes), outcomes,
                   int(run["steps"]), float(run.get("epochs", 0.0)), float(run.get("final_loss", float("nan"))),
                   device=str(report.get("device", "cpu")), **kwargs)

    def to_dict(self) -> dict[str, Any]:
        return to_mapping(self)

    @classmethod
    def read(cls, path: Path) -> "CellSummary":
        """The summary in ``path`` (exit-2 ``InputError`` naming the file and field when bad)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise InputError(f"cannot read a cell summary: {err}", str(path)) from None
        try:
            return from_mapping(cls, data, "")
        except InputError as err:
            raise err.located(path) from None

    def write(self, path: Path) -> Path:
        """Write to ``path`` whole (a temporary sibling renamed into place)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_text_whole(path, json.dumps(self.to_dict(), indent=1) + "\n")


def read_cells(folder: Path) -> dict[tuple[str, str], CellSummary]:
    """``(task, cell) -> summary`` of every ``*.json`` in ``folder`` (none when it is missing)."""
    out = {}
    for path in sorted(Path(folder).glob("*.json")) if Path(folder).is_dir() else []:
        s = CellSummary.read(path)
        out[s.task, s.cell] = s
    return out


def current_cells(cells: dict[tuple[str, str], CellSummary], revision: Callable[[str], int],
                  setting: str | None = None) -> tuple[dict[tuple[str, str], CellSummary], list[str]]:
    """The summaries recorded under their task's current revision (``revision(task)``; a
    summary without ``extra["task_revision"]`` is revision 1) and, when ``setting`` is given,
    under that policy setting (``extra["setting"]``), with one line for each left out: a task
    whose expert or evaluation set has changed since, or another policy, makes another table."""
    keep, stale = {}, []
    for (task, cell), s in cells.items():
        have, now = int(s.extra.get("task_revision", 1)), int(revision(task))
        made_with = s.extra.get("setting")
        if have != now:
            stale.append(f"{task} {cell}: left out, recorded under task revision {have} (now {now}); run it again")
        elif setting is not None and made_with != setting:
            stale.append(f"{task} {cell}: left out, trained with the policy setting {made_with!r}, not {setting!r}")
        else:
            keep[task, cell] = s
    return keep, stale


def retire(path: Path) -> Path:
    """Move the summary at ``path`` to ``superseded/`` beside it, named with the task revision
    it was recorded under (``build_bridge_30_rev2.json``), so the cell can run again under the
    current revision without overwriting the record. Refuses to replace a file already there."""
    path = Path(path)
    summary = CellSummary.read(path)
    dst = path.parent / "superseded" / f"{path.stem}_rev{int(summary.extra.get('task_revision', 1))}.json"
    if dst.exists():
        raise InputError(f"{dst} already exists; move one of the two by hand", str(path))
    dst.parent.mkdir(parents=True, exist_ok=True)
    os.replace(path, dst)
    return dst
