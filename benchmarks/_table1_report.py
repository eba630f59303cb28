"""Table 1's printed report: the full-success table, the ladder (L1, L2), per-cell details and the
success-vs-demos plot, all from cell summaries (``r2rdreamer.policy.cells.CellSummary``)."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

from r2rdreamer.utils.stats import newcombe, wilson

# "100": more workspace demos than the protocol's largest baseline, for diagnostics (not a Table 1 column of its own)
CELLS = ("1", "1+aug", "1+aug-wan", "5", "15", "30", "100")
LABELS = {"1": "1 source demo", "1+aug": "1 source + R2RDreamer (classical)",
          "1+aug-wan": "1 source + R2RDreamer (wan)"}
L1_TRIALS, L1_TARGET, L2_TARGET = 10, 8, 0.5


def table(cells: dict, tasks: list[str]) -> str:
    """Full task success per cell and task, then the ``1+aug`` minus ``1`` differences (the headline)
    and the ``1+aug`` minus ``15`` differences (the project's second target), and for the learned
    completion ``1+aug-wan`` minus ``1`` and minus ``1+aug``, where both cells are in."""
    lines = ["| data | " + " | ".join(tasks) + " |", "|---" * (len(tasks) + 1) + "|"]
    for cell in CELLS:
        if not any((t, cell) in cells for t in tasks):
            continue
        row = []
        for task in tasks:
            s = cells.get((task, cell))
            if s is None:
                row.append("not run")
                continue
            lo, hi = wilson(s.successes, s.trials)
            row.append(f"{100 * s.successes / s.trials:.1f}% ({s.successes}/{s.trials}; {100 * lo:.0f}-{100 * hi:.0f}%)")
        lines.append(f"| {LABELS.get(cell, f'{cell} workspace demos')} | " + " | ".join(row) + " |")
    diffs = [difference_line(cells, tasks, "1+aug", "1", "1 source + R2RDreamer minus 1 source"),
             difference_line(cells, tasks, "1+aug", "15", "1 source + R2RDreamer minus 15 workspace demos"),
             difference_line(cells, tasks, "1+aug-wan", "1", "1 source + R2RDreamer (wan) minus 1 source"),
             difference_line(cells, tasks, "1+aug-wan", "1+aug",
                             "1 source + R2RDreamer, learned (wan) minus classical completion")]
    return "\n".join(lines) + "".join(f"\n\n{d}" for d in diffs if d)


def difference_line(cells: dict, tasks: list[str], a: str, b: str, title: str) -> str:
    """Cell ``a``'s full success minus cell ``b``'s, in points with its Newcombe 95% interval, for
    every task where both are in; "" where none has both."""
    diffs = []
    for task in tasks:
        x, y = cells.get((task, a)), cells.get((task, b))
        if x and y:
            d, lo, hi = newcombe(x.successes, x.trials, y.successes, y.trials)
            diffs.append(f"{task}: {100 * d:+.1f} points (95% CI {100 * lo:+.1f} to {100 * hi:+.1f})")
    return f"{title}: " + "; ".join(diffs) if diffs else ""


def ladder(cells: dict, tasks: list[str], presets: dict | None = None) -> str:
    """L1 (memorisation) and L2 (generalisation is possible) per task, with their targets. L1 comes
    from the task's cell 1, else from ``presets`` (``policy_presets.py``'s row of the same variant,
    the same one-demo training and check)."""
    l1, l2 = [], []
    for task in tasks:
        one, thirty = cells.get((task, "1")), cells.get((task, "30"))
        at = one.extra.get("at_source") if one else None
        row = (presets or {}).get(task)
        if at:
            l1.append(f"{task} {at['successes']}/{at['trials']}")
        elif row:
            l1.append(f"{task} {row['successes']}/{row['trials']} (policy_presets.py)")
        else:
            l1.append(f"{task} not run")
        l2.append(f"{task} {thirty.successes}/{thirty.trials}" if thirty else f"{task} not run")
    return (f"L1 memorisation, the 1-demo policy from its own configuration (target >= {L1_TARGET}/{L1_TRIALS} "
            f"on every task): " + ", ".join(l1) + f"\nL2 generalisation, 30 workspace demos on the held-out set "
            f"(target >= {L2_TARGET:.0%} on three of four tasks): " + ", ".join(l2))


def preset_rows(path: Path, variant: str) -> dict:
    """``policy_presets.py``'s committed rows of ``variant``, per task (the last one of each)."""
    if not path.is_file():
        return {}
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {r["task"]: r for r in rows if r.get("variant") == variant}


def details(cells: dict, tasks: list[str]) -> str:
    """Per cell: epochs, final loss, wall time, device, coverage, where the first grasps closed; the
    sub-goals reached."""
    lines = []
    for task in tasks:
        for cell in CELLS:
            s = cells.get((task, cell))
            if s is None:
                continue
            stages: dict[str, int] = {}
            for t in s.outcomes:
                for name in t.get("stages") or ():
                    stages[name] = stages.get(name, 0) + 1
            cover = f", coverage {s.extra['coverage']:.2f}" if "coverage" in s.extra else ""
            at = s.extra.get("at_source")
            cover += f", {at['successes']}/{at['trials']} from its first training demo's configuration" if at else ""
            cover += grasp_line(s.outcomes, "held out") + (grasp_line(at["outcomes"], "from its own") if at else "")
            teach = s.extra.get("object_loss")
            cover += (f", object loss x{teach['weight']:g} (final {teach['final_object_loss']:.4f})"
                      if teach and teach.get("final_object_loss") is not None else "")
            lines.append(f"  {task} {cell}: {budget_line(s)}, final loss {s.final_loss:.4f}{cover}; stages reached: "
                         + (", ".join(f"{k} {v}/{s.trials}" for k, v in stages.items()) or "none"))
    return "\n".join(lines)


def budget_line(s) -> str:
    """A cell's steps, epochs and seconds. ``seconds`` is the last process's wall time only, so a
    training resumed from a checkpoint adds its earlier processes' training (``policy train``'s own
    total, kept as ``training_process_seconds``), and a warm restart (``continue``) names the run
    it started from and that run's budget."""
    text = f"{s.steps} steps = {s.epochs:.1f} epochs"
    held = s.extra.get("validation") or {}
    if held.get("stopped_at"):
        n = held["patience"]
        text += f" (stopped on its held-out loss, {n} check{'s' if n != 1 else ''} after its lowest)"
    if held.get("kept_step") is not None:
        text += f", the weights of step {held['kept_step']} kept (held-out loss {held['lowest_loss']:.4f})"
    before = s.extra.get("continued_from")
    if before:
        text += f" after {before['steps']} steps = {before['epochs']:.1f} epochs of {before['run']}"
    trained = s.extra.get("training_process_seconds")
    if s.extra.get("resumed_at_step") and trained is not None:
        total = trained + s.seconds - s.train_seconds
        return text + (f", {total:.0f} s on {s.device} ({trained:.0f} s of training over its processes, resumed at "
                       f"step {s.extra['resumed_at_step']})")
    return text + f", {s.seconds:.0f} s on {s.device}"


def grasp_line(outcomes, where: str) -> str:
    """The trials' first closes against the expert's first grasp (``policy eval``'s
    ``grasp_error_m``), as ", first close X cm from the expert's (n/N closed, WHERE)"; empty for
    summaries written before eval recorded it."""
    if not outcomes or all("grasp_error_m" not in t for t in outcomes):
        return ""
    errors = [t["grasp_error_m"] for t in outcomes if t.get("grasp_error_m") is not None]
    if not errors:
        return f", the gripper never closed (0/{len(outcomes)}, {where})"
    offsets = [t["grasp_offset_m"] for t in outcomes if t.get("grasp_offset_m")]
    split = (f"; {100 * statistics.median(math.hypot(*o[:2]) for o in offsets):.1f} cm in x-y, "
             f"{100 * statistics.median(o[2] for o in offsets):+.1f} cm in height" if offsets else "")
    return (f", first close a median {100 * statistics.median(errors):.1f} cm from the expert's first grasp{split} "
            f"({len(errors)}/{len(outcomes)} closed, {where}){follow_line(outcomes)}")


def follow_line(outcomes) -> str:
    """How far the first closes follow the expert's first grasps over the trials: the least-squares
    slope of the policy's (x, y) on the expert's, per axis (1: it follows the objects; 0: it closes
    in one place whatever the scene); empty for fewer than 8 closed trials, for summaries written
    before they kept ``first_close``, and where the expert's grasp spreads less than 1 cm on an axis
    (rollouts from one configuration, ``at_source``: no slope to fit)."""
    import numpy as np

    pairs = [(t["first_close"], t["grasp_offset_m"]) for t in outcomes
             if t.get("first_close") and t.get("grasp_offset_m")]
    if len(pairs) < 8:
        return ""
    close = np.array([p[0][:2] for p in pairs])
    expert = close - np.array([p[1][:2] for p in pairs])
    centred = expert - expert.mean(0)
    if (centred.std(0) < 0.01).any():
        return ""
    slope = (centred * (close - close.mean(0))).sum(0) / (centred**2).sum(0)
    return f"; it follows the expert's grasp with a slope of {slope[0]:.2f} in x and {slope[1]:.2f} in y"


def plot(cells: dict, task: str, path: Path) -> None:
    """Success against the number of source demos: workspace demos as a line, 1 + R2RDreamer as
    points at one source demo, 95% Wilson bars."""
    from r2rdreamer.utils.plots import success_plot

    def point(s) -> tuple[float, float, float, float]:
        x = 1.0 if s.cell == "1" or s.cell.startswith("1+") else float(s.cell)  # "15", "100": their counts
        return (x, s.successes / s.trials, *wilson(s.successes, s.trials))

    series = {"scripted demos (1 source; 5 or more over the workspace)":
              [point(cells[task, c]) for c in ("1", "5", "15", "30", "100") if (task, c) in cells]}
    for cell in ("1+aug", "1+aug-wan"):
        if (task, cell) in cells:
            series[LABELS[cell]] = [point(cells[task, cell])]
    success_plot(series, path, f"{task}: Diffusion Policy full success on the held-out configurations")
    print(f"plot: {path}")


def across_settings(root: Path, protocol: str, tasks: list[str], revision, diagnostic: set[str]) -> str:
    """Every committed policy setting's cells that bear on the ladder and the table (1, 1+aug, 30,
    100), per task: the root of ``root`` is the ``protocol`` setting, each sub-folder another one
    (``superseded`` and cells of an older task revision are left out). Settings in ``diagnostic``
    read the objects' exact poses instead of images: they bound what locating the objects buys and
    do not count for L2. Ends with L2's best image-setting figure per task and, where an image
    setting has 100-demo cells, the same figure from 100 demos: a rung above the issue's 30, named
    as such and never read as L2."""
    from r2rdreamer.policy.cells import current_cells, read_cells

    folders = [(protocol, root)] + sorted((p.name, p) for p in root.iterdir() if p.is_dir() and p.name != "superseded")
    rows: dict[str, list[tuple[int, str]]] = {t: [] for t in tasks}
    best: dict[str, dict[str, tuple[int, int]]] = {"30": {}, "100": {}}  # per demo count, an image setting's best
    tried: dict[str, dict[str, int]] = {"30": {}, "100": {}}
    for name, folder in folders:
        done, _ = current_cells(read_cells(folder), revision, name)
        for (task, cell), s in sorted(done.items()):
            if task not in rows or cell not in ("1", "1+aug", "30", "100"):
                continue
            rows[task].append((CELLS.index(cell), f"{cell} {s.successes}/{s.trials} {name}{'*' * (name in diagnostic)}"))
            if cell in best and name not in diagnostic:
                tried[cell][task] = tried[cell].get(task, 0) + 1
                best[cell][task] = max(best[cell].get(task, (-1, 0)), (s.successes, s.trials))
    lines = ["Committed cells in every setting (held-out full success; * reads the objects' exact poses, no "
             "images: a diagnostic):"]
    lines += [f"  {t}: " + ("; ".join(r for _, r in sorted(rows[t])) or "none") for t in tasks]
    lines.append(rung_line("L2 in any image setting, the best 30-demo cell", best["30"], tried["30"], tasks))
    if best["100"]:
        lines.append(rung_line("L2 at 100 demos (a deviation from L2's 30, not L2), the best 100-demo image cell",
                               best["100"], tried["100"], tasks))
    return "\n".join(lines)


def rung_line(title: str, best: dict[str, tuple[int, int]], tried: dict[str, int], tasks: list[str]) -> str:
    """One rung's figure per task (its best cell's successes, out of how many settings tried) and
    whether it holds: at least ``L2_TARGET`` of the trials on three of the four tasks."""
    per_task = [f"{t} {best[t][0]}/{best[t][1]} at best of {tried[t]} setting(s)" if t in best else f"{t} not run"
                for t in tasks]
    met = sum(1 for wins, trials in best.values() if wins >= L2_TARGET * trials)
    return (f"{title} (target >= {L2_TARGET:.0%} on three of four tasks): " + ", ".join(per_task)
            + f": {'met' if met >= 3 else 'not met'} ({met} of {len(tasks)})")
