"""The paper's Table 1 protocol in the simulator: does 1 source demo + R2RDreamer beat 1 demo?

For each task, Diffusion Policy (`cpu` preset) is trained and evaluated closed-loop on the
task's 32 held-out configurations for these cells:

- `1`: one scripted source demo;
- `1+aug`: that demo plus `--num` R2RDreamer demos augmented from it (classical completion);
- `5`, `15`, `30`: that many scripted demos from the source region (the "human" baseline).

Every cell's result is written to `OUT/cells/<task>_<cell>.json` as soon as it is done, and a
cell with a result is skipped, so the table fills over several runs (`--tasks`, `--cells`).
The table is printed in the paper's layout with 95% Wilson intervals (32 trials) and the
`1+aug` minus `1` difference with its Newcombe interval, then per cell the trials in which the
policy moved or lifted any object, overall and per object (a sign of interaction where full
success is 0/32), and reached each of the task's sub-goals (`Task.stages`, e.g. "onion in the
pot"), with the `1+aug` cell's difference against every source-demo cell. Two plots against
the number of source demos: `OUT/<task>_success.png` (success) and `OUT/<task>_lifted.png`
(trials that lifted any object). `--reevaluate` runs `policy eval` again on the selected cells
that are done (their training is kept), for reports written before `policy eval` recorded what
it records now; evaluation is seeded, so it stops if any trial's previous outcome changes.

    .venv/bin/python benchmarks/table1.py --out table1 [--tasks pot_food] [--cells 1,1+aug]
        [--num 100] [--steps 3000] [--size 96x96] [--seed 0] [--trials 32] [--reevaluate]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

EXE = str(Path(sys.executable).with_name("r2rdreamer"))
CELLS = ("1", "1+aug", "5", "15", "30")


def cli(*args: str) -> str:
    done = subprocess.run([EXE, *args], capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"r2rdreamer {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return done.stdout


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion ``k / n``."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe(k1: int, n1: int, k0: int, n0: int) -> tuple[float, float, float]:
    """``p1 - p0`` and its 95% interval (Newcombe's hybrid score method)."""
    p1, p0 = k1 / n1, k0 / n0
    l1, u1 = wilson(k1, n1)
    l0, u0 = wilson(k0, n0)
    d = p1 - p0
    return d, d - math.sqrt((p1 - l1) ** 2 + (u0 - p0) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p0 - l0) ** 2)


def subset(src: Path, dst: Path, count: int, extra: list[Path] = ()) -> Path:
    """The first ``count`` episodes of ``src`` (plus every episode of ``extra``) as one LeRobot
    dataset with RGB, state and action only (what the policy reads)."""
    from r2rdreamer.io import open_dataset, write_dataset

    def strip(ep):
        cams = {k: dataclasses.replace(c, depth=None, masks=None) for k, c in ep.cameras.items()}
        return dataclasses.replace(ep, cameras=cams)

    def episodes():
        reader = open_dataset(src)
        for i in range(count):
            yield strip(reader.episode(i))
        for path in extra:
            r = open_dataset(path)
            for i in range(len(r)):
                yield strip(r.episode(i))

    if not dst.exists():
        write_dataset(episodes(), dst, "lerobot")
    return dst


def run_cell(task: str, cell: str, root: Path, args) -> dict:
    sources = root / "data" / f"{task}_sources"
    if not sources.exists():
        cli("sim", "record", "--task", task, "--episodes", "30", "--seed", str(args.seed), "--out", str(sources),
            "--size", args.size, "--cameras", "front", "--quiet")
    t0 = time.perf_counter()
    if cell == "1+aug":
        aug = root / "data" / f"{task}_aug{args.num}"
        if not (aug / "dataset").exists():
            cli("augment", str(sources), "--episodes", "0", "--out", str(aug), "--num", str(args.num), "--seed",
                str(args.seed), "--workers", "2", "--previews", "0", "--quiet")
        data = subset(sources, root / "data" / f"{task}_1+aug{args.num}", 1, [aug / "dataset"])
    else:
        data = subset(sources, root / "data" / f"{task}_{cell}", int(cell))
    run = run_dir(root, task, cell)
    if not run.exists():
        shutil.rmtree(run.with_name(f".{run.name}.partial"), ignore_errors=True)
        cli("policy", "train", str(data), "--out", str(run), "--steps", str(args.steps), "--seed", str(args.seed))
    train_s = time.perf_counter() - t0
    report = evaluate(run, task, args)
    rotation = json.loads((run / "run.json").read_text())["policy_action_spec"].get("rotation")
    return {"task": task, "cell": cell, "successes": report["successes"], "trials": report["trials"],
            "steps": args.steps, "rotation": rotation, "num": args.num if cell == "1+aug" else None, "size": args.size,
            "seconds": round(time.perf_counter() - t0), "train_seconds": round(train_s),
            "finished": time.strftime("%Y-%m-%d %H:%M")}


def run_dir(root: Path, task: str, cell: str) -> Path:
    """The ``policy train`` folder of a cell (its ``eval/eval.json`` is the cell's evaluation)."""
    return root / "runs" / f"{task}_{cell}"


def evaluate(run: Path, task: str, args) -> dict:
    cli("policy", "eval", str(run), "--task", task, "--videos", "2", "--trials", str(args.trials))
    return json.loads((run / "eval" / "eval.json").read_text())


def reevaluate(path: Path, root: Path, args) -> None:
    """Evaluate a finished cell's run again. Every trial's recorded outcome must come out the
    same (seeded evaluation): each field of the previous ``eval.json``'s trials is compared."""
    cell = json.loads(path.read_text())
    run = run_dir(root, cell["task"], cell["cell"])
    before = json.loads((run / "eval" / "eval.json").read_text())["per_trial"]
    report = evaluate(run, cell["task"], args)
    changed = [t["index"] for t, old in zip(report["per_trial"], before) if any(t.get(k) != v for k, v in old.items())]
    if changed or len(before) != len(report["per_trial"]):
        raise SystemExit(f"{run}: re-evaluation changed the outcome of trials {changed} "
                         f"({len(before)} trials before, {len(report['per_trial'])} now)")
    path.write_text(json.dumps({**cell, "reevaluated": time.strftime("%Y-%m-%d %H:%M")}, indent=1))
    print(f"{cell['task']} {cell['cell']}: re-evaluated, {len(before)} trials as before, "
          f"{report['successes']}/{report['trials']}", flush=True)


def table(results: dict[tuple[str, str], dict], tasks: list[str]) -> str:
    lines = ["| data | " + " | ".join(tasks) + " |", "|---" * (len(tasks) + 1) + "|"]
    for cell in CELLS:
        row = []
        for task in tasks:
            r = results.get((task, cell))
            if r is None:
                row.append("not run")
                continue
            lo, hi = wilson(r["successes"], r["trials"])
            row.append(f"{100 * r['successes'] / r['trials']:.1f}% ({r['successes']}/{r['trials']}; "
                       f"{100 * lo:.0f}-{100 * hi:.0f}%)")
        label = {"1": "1 source demo", "1+aug": "1 source + R2RDreamer"}.get(cell, f"{cell} source demos")
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    diffs = []
    for task in tasks:
        a, b = results.get((task, "1+aug")), results.get((task, "1"))
        if a and b:
            d, lo, hi = newcombe(a["successes"], a["trials"], b["successes"], b["trials"])
            diffs.append(f"{task}: {100 * d:+.1f} points (95% CI {100 * lo:+.1f} to {100 * hi:+.1f})")
    return "\n".join(lines) + ("\n\n1 source + R2RDreamer minus 1 source: " + "; ".join(diffs) if diffs else "")


def main() -> None:
    from r2rdreamer.sim.tasks import TASKS

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--cells", default=",".join(CELLS))
    ap.add_argument("--num", type=int, default=100, help="augmented demos in the 1+aug cell")
    ap.add_argument("--steps", type=int, default=3000, help="policy training steps per cell")
    ap.add_argument("--size", default="96x96")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, default=32, help="held-out configurations per cell (32 = the protocol)")
    ap.add_argument("--reevaluate", action="store_true", help="run policy eval again on the selected finished cells")
    args = ap.parse_args()
    tasks, cells = args.tasks.split(","), args.cells.split(",")
    for c in cells:
        if c not in CELLS:
            raise SystemExit(f"unknown cell {c!r} ({', '.join(CELLS)})")
    (args.out / "cells").mkdir(parents=True, exist_ok=True)
    for task in tasks:
        for cell in cells:
            path = args.out / "cells" / f"{task}_{cell}.json"
            if path.exists():
                if args.reevaluate:
                    reevaluate(path, args.out, args)
                continue
            result = run_cell(task, cell, args.out, args)
            path.write_text(json.dumps(result, indent=1))
            print(f"{task} {cell}: {result['successes']}/{result['trials']} in {result['seconds']} s", flush=True)
    results = {}
    for path in sorted((args.out / "cells").glob("*.json")):
        r = json.loads(path.read_text())
        results[r["task"], r["cell"]] = r
    print(f"\nDiffusion Policy (cpu preset, {args.steps} steps, {args.size}), success on 32 held-out "
          f"configurations:\n")
    print(table(results, list(TASKS)))
    for task in tasks:
        print(interaction(args.out, task))
        plot(results, task, args.out / f"{task}_success.png")
        lifted_plot(args.out, task, args.out / f"{task}_lifted.png")


def eval_reports(root: Path, task: str) -> dict[str, dict]:
    """Cell -> the ``eval.json`` of its run, for the cells that have one."""
    paths = {cell: run_dir(root, task, cell) / "eval" / "eval.json" for cell in CELLS}
    return {cell: json.loads(p.read_text()) for cell, p in paths.items() if p.is_file()}


def interaction(root: Path, task: str) -> str:
    """Per cell, the held-out trials in which the policy moved / lifted any object and reached each
    of the task's stages (from each run's ``eval.json``; reports without ``stages`` show none),
    and the ``1+aug`` minus each source-demo cell's difference of each with its Newcombe interval."""
    reports = eval_reports(root, task)
    counts: dict[str, dict[str, tuple[int, int]]] = {}
    lines = [f"\n{task}: trials that moved / lifted any object (more than 3 cm), and per object; trials that "
             f"reached each stage"]
    for cell, report in reports.items():
        trials, n = report["per_trial"], len(report["per_trial"])
        counts[cell] = {"moved": (sum(bool(t["moved"]) for t in trials), n),
                        "lifted": (sum(bool(t["lifted"]) for t in trials), n),
                        **{f"stage '{s}'": (k, n) for s, k in report.get("stages", {}).items()}}
        per_object = ", ".join(f"{name} {report['moved'][name]}/{report['lifted'][name]}" for name in report["moved"])
        stages = ", ".join(f"{s} {k}/{n}" for s, k in report.get("stages", {}).items()) or "not recorded"
        lines.append(f"  {cell}: moved {counts[cell]['moved'][0]}/{n}, lifted {counts[cell]['lifted'][0]}/{n}; "
                     f"moved/lifted per object: {per_object}; stages: {stages}")
    for base in (c for c in CELLS if c != "1+aug" and c in counts and "1+aug" in counts):
        for what, (k1, n1) in counts["1+aug"].items():
            if what in counts[base]:
                d, lo, hi = newcombe(k1, n1, *counts[base][what])
                lines.append(f"  1+aug minus {base}, {what}: {100 * d:+.1f} points "
                             f"(95% CI {100 * lo:+.1f} to {100 * hi:+.1f})")
    return "\n".join(lines)


def plot(results: dict[tuple[str, str], dict], task: str, path: Path) -> None:
    """Success against the number of source demos (see :func:`cells_plot`)."""
    counts = {cell: (r["successes"], r["trials"]) for (t, cell), r in results.items() if t == task}
    cells_plot(counts, path, f"{task}: Diffusion Policy success on the held-out configurations")


def lifted_plot(root: Path, task: str, path: Path) -> None:
    """Share of held-out trials that lifted any object against the number of source demos."""
    counts = {cell: (sum(bool(t["lifted"]) for t in r["per_trial"]), r["trials"])
              for cell, r in eval_reports(root, task).items()}
    cells_plot(counts, path, f"{task}: held-out trials that lifted any object")


def cells_plot(counts: dict[str, tuple[int, int]], path: Path, title: str) -> None:
    """Cell -> (k, n) plotted against the number of source demos: scripted demos as a line,
    1 + R2RDreamer as a point at one source demo, 95% Wilson bars."""
    from r2rdreamer.plots import success_plot

    def point(cell: str) -> tuple[float, float, float, float]:
        k, n = counts[cell]
        return (1.0 if cell == "1+aug" else float(cell), k / n, *wilson(k, n))

    series = {"scripted source demos": [point(c) for c in CELLS if c != "1+aug" and c in counts]}
    if "1+aug" in counts:
        series["1 source + R2RDreamer"] = [point("1+aug")]
    success_plot(series, path, title)
    print(f"plot: {path}")

if __name__ == "__main__":
    main()
