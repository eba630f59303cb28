"""The run report of ``augment`` (``augment_report.json``): what was requested and produced, the
candidates drawn, why they were rejected (with advice), seconds per stage, per source."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from r2rdreamer.augment.jobs import JobResult
from r2rdreamer.augment.rundir import RunDir
from r2rdreamer.core.errors import InputError
from r2rdreamer.editing.diagnose import REASONS, advice
from r2rdreamer.geometry.camera import transform_points


def run_report(results: list[JobResult], workers: int | str, fmt: str, completion: str,
               config_digest: str) -> dict[str, Any]:
    """The run summary over every job (``results`` in source, augment-index order);
    ``workers``: the local process count, or ``"ray"``. ``per_node``: per machine that ran jobs,
    the jobs, the episodes it produced and its seconds per stage."""
    seconds, rejections, details, failed = Counter(), Counter(), Counter(), {}
    per_source: dict[str, dict] = {}
    per_node: dict[str, dict] = {}
    for r in results:
        seconds.update(r.seconds)
        node = per_node.setdefault(r.node or "unknown", {"jobs": 0, "episodes": [], "seconds": Counter()})
        node["jobs"] += 1
        node["seconds"].update(r.seconds)
        if r.episode_id is not None:
            node["episodes"].append(r.episode_id)
        rejections.update(r.rejections)
        details.update(r.details)
        src = per_source.setdefault(r.source, {"requested": 0, "produced": 0, "attempts": 0, "rejections": Counter(),
                                               "details": Counter(), "warnings": list(r.warnings)})
        src["requested"] += 1
        src["produced"] += r.episode_id is not None
        src["attempts"] += r.attempts
        src["rejections"].update(r.rejections)
        src["details"].update(r.details)
        if r.episode_id is None:
            failed.setdefault(r.source, []).append({"augment_index": r.augment_index, "attempts": r.attempts,
                                                   "rejections": r.rejections})
    produced = [r.episode_id for r in results if r.episode_id is not None]
    placements = {r.episode_id: placed_objects(r) for r in results if r.episode_id is not None}
    return {
        "requested": len(results), "produced": len(produced), "attempts": sum(r.attempts for r in results),
        "rejections": {r: rejections[r] for r in REASONS if rejections[r]}, "advice": advice(details),
        "per_source": {k: {**v, "rejections": {r: v["rejections"][r] for r in REASONS if v["rejections"][r]},
                           "details": dict(v["details"].most_common()), "advice": advice(v["details"])}
                       for k, v in per_source.items()},
        "failed_plans": failed,
        "seconds": dict(seconds),
        "per_node": {k: {**v, "seconds": {s: round(t, 3) for s, t in v["seconds"].items()}}
                     for k, v in sorted(per_node.items())},
        "workers": workers, "format": fmt, "completion": completion,
        "config": config_digest, "episodes": produced, "placements": placements,
    }


def placed_objects(result: JobResult) -> dict[str, dict[str, float]]:
    """Per object of a produced episode, where its source centre was placed (world ``x``, ``y``
    in metres) and the edit's turn about the vertical (``yaw_deg``)."""
    out = {}
    for name, T in result.placement.items():
        T = np.asarray(T, dtype=np.float64)
        x, y, _ = transform_points(T, result.pivots.get(name, np.zeros(3)))
        out[name] = {"x": round(float(x), 4), "y": round(float(y), 4),
                     "yaw_deg": round(float(np.degrees(np.arctan2(T[1, 0], T[0, 0]))), 2)}
    return out


def check_produced(report: dict[str, Any], run: RunDir) -> None:
    """A run that produced nothing is refused (exit 2), its report kept for the diagnosis."""
    if report.get("produced") == 0:
        counts = ", ".join(f"{k} {v}" for k, v in report.get("rejections", {}).items()) or "none"
        first = (report.get("advice") or ["widen or loosen editing.sampling"])[0]
        raise InputError(f"no feasible plan in {report.get('attempts', 0)} candidates (rejections: {counts}); commonest: "
                         f"{first}; see {run.report}", str(run.root))


REPORT_JSON = "augment_report.json"
# what every reader of a run's report needs: key -> type
REPORT_FIELDS: dict[str, type] = {"requested": int, "produced": int, "episodes": list}


def load_run_report(run: Path) -> dict:
    """``RUN/augment_report.json`` parsed and checked (``InputError`` naming the file and the
    field when it is missing, not JSON, or lacks what a reader of it needs)."""
    import json

    run = Path(run)
    path = run / REPORT_JSON
    if not path.is_file():
        raise InputError(f"is not an augment run (no {REPORT_JSON}; write one with `r2rdreamer augment`)", str(run))
    try:
        report = json.loads(path.read_text())
    except (ValueError, OSError) as err:
        raise InputError(f"is not valid JSON ({err})", str(path)) from None
    if not isinstance(report, dict):
        raise InputError("must contain a JSON object", str(path))
    for key, tp in REPORT_FIELDS.items():
        if not isinstance(report.get(key), tp) or isinstance(report.get(key), bool):
            raise InputError(f"missing or not {'a list' if tp is list else 'an integer'} (a damaged or foreign "
                             "report; re-run augment)", f"{path}: {key}")
    return report
