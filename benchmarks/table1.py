"""The paper's Table 1 protocol in the simulator: does 1 source demo + R2RDreamer beat 1 demo?

For each task, Diffusion Policy (the `--variant`'s setting, `long64` by default: the one that
passed L1 on pot_food, 64x64 images, 10000 steps, EMA, cosine LR, DDPM 100) is trained and evaluated
closed-loop on the task's 32 held-out configurations (outside every object's source region)
for these cells:

- `1`: one scripted source demo, recorded in the source region (`sim record --seed SEED`);
- `1+aug`: that demo plus `--num` R2RDreamer demos augmented from it with every object's
  placement region set to the task's workspace (classical completion);
- `1+aug-wan`: the same with the learned completion backend: `--wan-checkpoint CKPT`, or
  `small-cpu` trained here for `--wan-steps` on pairs of the task's own source demo at the
  policy's image resolution, which augmentation runs it at (`_completion_cell.py`); only when asked for;
- `5`, `15`, `30`: that many scripted demos drawn anywhere in the task's workspace
  (`sim record --placement workspace`), as a person collecting demos spreads the objects;
  their draws never repeat an evaluation configuration;
- `100` (only when asked for): 100 workspace demos, whose first 30 are the `30` cell's, for
  diagnostics of how many demos a setting needs (not one of the paper's cells). The report's
  last lines name, per task, the best image setting's `30` cell (L2) and, where there are any,
  its best `100` cell: "L2 at 100 demos", a rung above the issue's 30, never counted as L2.

Training budget, one rule for every cell: `max(--steps, ceil(--min-epochs x frames / batch))`
steps, so no dataset is starved; each cell reports its epochs and final loss. The headline is
full task success (95% Wilson intervals) and the `1+aug` minus `1` difference with its
Newcombe interval; the task's sub-goals are a secondary table. The ladder that must hold
before a figure is called a result: L1, the `1` cell's policy rolled out 10 times from its own
source configuration succeeds at least 8 times; L2, the `30` cell succeeds on at least half of
the held-out configurations. For the `1+aug` cells, the coverage: the share of held-out
configurations whose every object pose lies inside the range the augmented placements span.

Each finished cell writes a summary to `--cells-dir` (default `docs/results/cells/`,
committed); a cell with a summary is skipped, and the table and plots are rebuilt from the
summaries alone. A summary records its task's revision (`Task.revision`); one recorded under an
earlier revision (the task's expert or evaluation set has changed since) is left out of the
table, said so, and run again. A summary also records its policy setting (the `--variant`, or the
`--policy-config` file's stem, with any other `--size` or `--steps`): only the `long64` cells
make the committed table in `docs/results/cells/`; another setting's go to a sub-folder named
after it, and a summary of another setting is never overwritten or mixed into a table.
A setting with an `encoder_pretrain` block (`pre64_128`, `frz64_128`, `frza64_128`) starts every cell of a task from one
image encoder pretrained for that task (`_pretrain.py`: the localisation probe's, saved to
`OUT/encoders/`; its command is in each cell's commands and its figures in the summary).
A setting with `continue: OTHER` (`oracle_w128_x2_128`) trains each cell on from OTHER's finished
run of the same cell under `--out` (its `policy/` as `pretrained`: a warm restart with the schedule
again), and its summary's `extra.continued_from` keeps that run's steps, epochs and final loss.
With `--heldout N`, each task also gets N workspace demos seeded by `--seed` + 1 that no cell trains on, and
every cell trained in that run logs its denoising loss on them every checkpoint (`policy train --val`; the
training itself is the same with or without it), kept in its summary's `extra.validation`.
A setting with `patience` or `keep_best` (`oracle_w128_best_128`) also stops each cell on them and keeps the
weights of its lowest held-out loss (`policy train --patience --keep-best`), so it needs `--heldout N`.
Datasets (`OUT/data/<size>/`) and checkpoints (`OUT/runs/<setting>/<task>_<cell>/`) stay
under `--out`, so settings can share one `--out`. A task past its first revision names them
with it (`build_bridge_r3_30`), so a new revision never reuses an earlier one's demos or
policies, and an existing recording of another revision is refused. An augmented dataset is
handed back to `augment` each time, which reuses its own finished run and refuses one made
with another completion checkpoint, config or seed.

    .venv/bin/python benchmarks/table1.py --out table1 [--tasks pot_food] [--cells 1,1+aug]
        [--num 200] [--variant long64] [--steps N] [--min-epochs 5] [--size WxH] [--seed 0] [--trials 32]
        [--eval-workers 1] [--eval-batch 8] [--policy-config P.yaml] [--preset cpu] [--heldout 16]
        [--wan-checkpoint CKPT | --wan-steps 2707 --wan-pairs 240] [--cells-dir docs/results/cells]
        [--plots DIR] [--table-only]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from r2rdreamer.core.errors import InputError
from r2rdreamer.core.files import write_text_whole

from _completion_cell import completion_checkpoint, wan_run_config
from _pretrain import pretrain_figures, with_pretrained_encoder
from _table1_report import CELLS, L1_TRIALS, across_settings, details, ladder, plot, preset_rows, table

EXE = str(Path(sys.executable).with_name("r2rdreamer"))
CELLS_DIR = Path("docs/results/cells")
PROTOCOL_VARIANT = "long64"  # the setting whose cells make the committed table (docs/results/cells/)
PRESETS_ROWS = Path(__file__).resolve().parents[1] / "docs" / "results" / "presets.jsonl"


def command(*args: str) -> str:
    """``r2rdreamer ARGS`` as a shell line."""
    return " ".join(["r2rdreamer", *map(shlex.quote, args)])


def cli(log: list[str], *args: str, echo: bool = False) -> str:
    """Run ``r2rdreamer ARGS`` (recorded in ``log``); stop the protocol on failure. With ``echo``
    its output lines are printed as they come (a training's progress), indented."""
    log.append(command(*args))
    if not echo:
        done = subprocess.run([EXE, *args], capture_output=True, text=True)
        if done.returncode:
            raise SystemExit(f"r2rdreamer {' '.join(args)} failed:\n{done.stderr[-2000:]}")
        return done.stdout
    lines = []
    with tempfile.TemporaryFile("w+") as err, subprocess.Popen(
            [EXE, *args], stdout=subprocess.PIPE, stderr=err, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"}) as p:
        for line in p.stdout:
            lines.append(line)
            print("  " + line, end="", flush=True)
        if p.wait():
            err.seek(0)
            raise SystemExit(f"r2rdreamer {' '.join(args)} failed:\n{err.read()[-2000:]}")
    return "".join(lines)


def made(log: list[str], path: Path, *args: str) -> Path:
    """``path``, made by ``r2rdreamer ARGS`` unless it exists; the command is recorded either
    way, so every cell lists all it was made from."""
    if path.exists():
        log.append(command(*args))
    else:
        cli(log, *args)
    return path


def recorded(log: list[str], path: Path, task: str, *args: str) -> Path:
    """``made`` for a ``sim record`` dataset, refusing one that exists but was recorded under
    another revision of ``task`` (its held-out set or placements have changed since)."""
    from r2rdreamer.sim.coverage import dataset_revision
    from r2rdreamer.sim.tasks import make_task

    if path.exists():
        have, now = dataset_revision(path), make_task(task).revision
        if have != now:
            raise InputError(f"{path}: recorded under {task} revision {have} (a recording that names none reads as "
                             f"1), the task is at revision {now}; remove it or use another --out")
    return made(log, path, *args)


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


def workspace_run_config(source: Path, task_name: str, path: Path) -> Path:
    """A run config whose every object's placement region is the task's workspace, for the
    source dataset's first episode (its recorded object poses turn the yaw ranges relative),
    with its look-alike objects kept in their source order (``sim.workspace.workspace_config``)."""
    import numpy as np
    import yaml

    from r2rdreamer.core.mapping import to_mapping
    from r2rdreamer.io import open_dataset
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.editing.config import EditConfig
    from r2rdreamer.sim.workspace import workspace_config

    block = open_dataset(source).episode(0).provenance.extra["sim"]
    poses = {k: np.asarray(v) for k, v in block["initial_object_poses"].items()}
    sampling = workspace_config(EditConfig(), make_task(task_name), poses).sampling
    block = {"regions": to_mapping(sampling.regions), "order": to_mapping(sampling.order)}
    return write_text_whole(path, yaml.safe_dump({"editing": {"sampling": block}}))


def cell_data(task: str, cell: str, root: Path, args, log: list[str]) -> tuple[Path, dict]:
    """The training dataset of a cell (made when missing; an augmented one checked by
    ``augment`` itself) and what to record about it."""
    from r2rdreamer.sim.coverage import coverage, dataset_placements
    from r2rdreamer.sim.tasks import make_task, revision_tag

    data, extra = root / "data" / args.size, {}  # a dataset per image size, shared by the settings
    name = revision_tag(task)  # a task revision never reuses an earlier one's data
    source = data / f"{name}_source"
    recorded(log, source, task, "sim", "record", "--task", task, "--episodes", "1", "--seed", str(args.seed), "--out",
             str(source), "--size", args.size, "--cameras", "front", "--quiet")
    if cell == "1":
        return subset(source, data / f"{name}_1", 1), extra
    if cell.startswith("1+aug"):
        completion, learned = ["--completion", "classical"], None
        config = workspace_run_config(source, task, data / f"{name}_workspace.yaml")
        if cell == "1+aug-wan":
            ckpt, learned = completion_checkpoint(source, data, name, args, log, cli, made)
            completion = ["--completion", "wan", "--completion-checkpoint", str(ckpt)]
            config = wan_run_config(config, learned["size"], data / f"{name}_workspace_wan.yaml")
        aug = data / f"{name}_{cell}{args.num}"
        # asked every time, not skipped where the dataset exists: augment reuses its own finished run and
        # refuses one made with other arguments (another checkpoint, config or seed) instead of passing it off
        cli(log, "augment", str(source), "--out", str(aug), "--num", str(args.num), "--seed", str(args.seed),
            "--config", str(config), "--workers", "2", "--previews", "0", "--quiet", *completion)
        placements = dataset_placements(aug / "dataset")
        extra = {"num": args.num, "augmented": len(placements),
                 "coverage": round(coverage(make_task(task).evaluation_set(), placements,
                                           look_alikes=make_task(task).look_alikes()), 4),
                 "placement_map": str(next((aug / "previews").glob("placements_*.png"), ""))}
        if learned is not None:
            extra["completion"] = learned
        return subset(source, data / f"{name}_{cell}{args.num}_train", 1, [aug / "dataset"]), extra
    count = max(30, int(cell))  # one recording serves 5, 15 and 30; a larger cell's starts with the same 30
    workspace = data / f"{name}_workspace{count}"
    recorded(log, workspace, task, "sim", "record", "--task", task, "--episodes", str(count), "--seed", str(args.seed),
             "--placement", "workspace", "--out", str(workspace), "--size", args.size, "--cameras", "front", "--quiet")
    return subset(workspace, data / f"{name}_{cell}", int(cell)), extra


def heldout_data(task: str, root: Path, args, log: list[str]) -> Path:
    """``--heldout`` workspace demos of ``task`` seeded by ``--seed`` + 1 (made when missing): demos
    no cell trains on (their draws repeat neither a training demo's nor an evaluation configuration)."""
    from r2rdreamer.sim.tasks import revision_tag

    path = root / "data" / args.size / f"{revision_tag(task)}_heldout{args.heldout}"
    return recorded(log, path, task, "sim", "record", "--task", task, "--episodes", str(args.heldout), "--seed",
                    str(args.seed + 1), "--placement", "workspace", "--out", str(path), "--size", args.size,
                    "--cameras", "front", "--quiet")


def frames_of(dataset: Path) -> int:
    from r2rdreamer.io import open_dataset

    reader = open_dataset(dataset)
    return sum(reader.episode(i).num_frames for i in range(len(reader)))


def apply_variant(args) -> None:
    """Fill ``--size``, ``--steps`` and ``--policy-config`` from ``--variant`` where not given (and
    ``--batch`` from the policy config, for the epoch count): the
    variant's settings (all but size and steps) go to ``OUT/policy_<variant>.yaml``. Also name the
    policy setting (``args.setting``: the variant, or the ``--policy-config`` file's stem, with any
    other ``--size`` or ``--steps``), which keys the runs and the summaries, and pick its
    ``--cells-dir`` where not given (``docs/results/cells``, or a sub-folder for other settings)."""
    import yaml

    from policy_presets import VARIANTS

    if args.variant not in VARIANTS:
        raise InputError(f"unknown variant {args.variant!r} ({', '.join(VARIANTS)})")
    settings = dict(VARIANTS[args.variant])
    size, steps = settings.pop("size", "96x96"), settings.pop("steps", 3000)
    args.window = settings.pop("window", None)  # image_crop per task: task_config()
    name = args.variant if args.policy_config is None else Path(args.policy_config).stem
    name += "".join(f"_{v}{unit}" for v, own, unit in ((args.size, size, ""), (args.steps, steps, "steps"))
                    if v is not None and v != own)
    args.setting = name
    if args.cells_dir is None:
        args.cells_dir = CELLS_DIR if name == PROTOCOL_VARIANT else CELLS_DIR / name
    args.size = args.size or size
    args.steps = args.steps or steps
    if args.policy_config is None:
        args.policy_config = args.out / f"policy_{args.variant}.yaml"
        args.policy_config.parent.mkdir(parents=True, exist_ok=True)
        write_text_whole(args.policy_config, yaml.safe_dump(settings))
    if args.preset is None:
        args.preset = settings.get("preset")
    used = yaml.safe_load(args.policy_config.read_text()) or {}
    if args.batch is None:  # the batch policy train will use, for the epoch count
        args.batch = int(used.get("batch", 8))
    stopping = [k for k in ("patience", "keep_best") if used.get(k)]
    if stopping and not args.heldout:
        raise InputError(f"the setting {name!r} stops on held-out demos ({', '.join(stopping)}): give --heldout N")


def continued_run(out: Path, setting: str, task: str, cell: str) -> Path:
    """The finished run of ``task``'s ``cell`` in the policy setting ``setting`` (under ``OUT/runs/``),
    which a ``continue`` variant trains on from; exits naming it when it is not there."""
    from r2rdreamer.sim.tasks import revision_tag

    run = out / "runs" / setting / f"{revision_tag(task)}_{cell}"
    if not (run / "run.json").is_file():
        raise InputError(f"{run}: no finished run of the setting {setting!r} to continue from; run that cell first")
    return run


def task_config(task: str, args, log: list[str], cell: str) -> Path | None:
    """The policy config a cell of ``task`` trains with: ``--policy-config``, or a per-task copy
    of it for a variant with a ``window`` (the z top in metres: ``image_crop`` is the window that
    holds the task's workspace in the front camera at ``--size``, ``benchmarks/_window.py``), an
    ``encoder_pretrain`` block (``encoder_weights`` is the task's pretrained encoder, made here
    unless it exists: ``benchmarks/_pretrain.py``) or a ``continue`` (the setting whose finished
    run of the same cell is the ``pretrained`` start: a warm restart)."""
    if args.policy_config is None:
        return None
    import yaml

    from _window import with_window

    settings = yaml.safe_load(args.policy_config.read_text()) or {}
    if args.window is None and "encoder_pretrain" not in settings and "continue" not in settings:
        return args.policy_config
    suffix = f"_{task}"
    if "continue" in settings:  # warm restart from another setting's finished run of the same cell
        earlier = continued_run(args.out, settings.pop("continue"), task, cell)
        settings["pretrained"], suffix = str(earlier / "policy"), f"_{task}_{cell}"
    if args.window is not None:
        settings = with_window({**settings, "window": args.window}, task, args.size)
    settings = with_pretrained_encoder(settings, task, args.size, args.out, log)
    path = args.policy_config.with_name(f"{args.policy_config.stem}{suffix}.yaml")
    return write_text_whole(path, yaml.safe_dump(settings))


def continued_summary(meta: dict) -> dict | None:
    """For a warm restart (``continue``), the run it started from: its folder, steps, epochs and
    final loss, so the cell's total budget can be read; ``None`` for a run from random weights or
    from a checkpoint that is not a ``policy train`` run (no ``run.json`` beside it)."""
    start = meta["config"].get("pretrained")
    if not start or not (Path(start).parent / "run.json").is_file():
        return None
    earlier = json.loads((Path(start).parent / "run.json").read_text())
    return {"run": str(Path(start).parent), "steps": earlier["steps"], "epochs": earlier["epochs"],
            "final_loss": earlier["final_loss"]}


def at_source_summary(report: dict) -> dict:
    """What a cell keeps of its rollouts from the first training demo's configuration: the
    count, each trial's outcome, and where the gripper ended (world metres; rollouts that end
    far apart from one configuration do not steer by the scene)."""
    from r2rdreamer.policy.cells import trial_outcomes

    return {"successes": report["successes"], "trials": report["trials"], "outcomes": list(trial_outcomes(report)),
            "ee_end": [t.get("ee_end") for t in report["per_trial"]]}


def run_cell(task: str, cell: str, root: Path, args):
    from r2rdreamer.policy.cells import CellSummary
    from r2rdreamer.sim.tasks import make_task, revision_tag

    log: list[str] = []
    t0 = time.perf_counter()
    data, extra = cell_data(task, cell, root, args, log)
    frames = frames_of(data)
    steps = max(args.steps, math.ceil(args.min_epochs * frames / args.batch))
    print(f"{task} {cell}: {frames} frames, training {steps} steps ({steps * args.batch / frames:.1f} epochs)", flush=True)
    run = root / "runs" / args.setting / f"{revision_tag(task)}_{cell}"
    if not run.exists():  # a killed training resumes from its checkpoint in .RUN.partial/
        config = task_config(task, args, log, cell)
        settings = ["--config", str(config)] if config else []
        if args.heldout:
            settings += ["--val", str(heldout_data(task, root, args, log))]
        cli(log, "policy", "train", str(data), "--out", str(run), "--steps", str(steps), "--seed", str(args.seed),
            *settings, *(["--preset", args.preset] if args.preset else []), echo=True)
    train_s = time.perf_counter() - t0
    workers = ["--workers", str(args.eval_workers), "--batch", str(args.eval_batch)]
    cli(log, "policy", "eval", str(run), "--task", task, "--videos", "2", "--trials", str(args.trials), "--seed", "0",
        *workers)
    # from the first training demo's own configuration: for cell 1 the ladder's first rung (memorise the one
    # demo); for the others whether the policy fits its own data, which tells under-fitting from not generalising
    cli(log, "policy", "eval", str(run), "--task", task, "--at-source", "--trials", str(L1_TRIALS), "--videos", "1",
        *workers)
    extra["at_source"] = at_source_summary(json.loads((run / "eval_source" / "eval.json").read_text()))
    report = json.loads((run / "eval" / "eval.json").read_text())
    meta = json.loads((run / "run.json").read_text())
    return CellSummary.from_eval(task, cell, report, meta, seconds=round(time.perf_counter() - t0, 1),
                                 train_seconds=round(train_s, 1), commands=tuple(log),
                                 seeds={"source": args.seed, "augment": args.seed, "policy": args.seed, "eval": 0},
                                 finished=time.strftime("%Y-%m-%d %H:%M"),
                                 extra={**extra, "task_revision": make_task(task).revision, "setting": args.setting,
                                        "preset": meta["config"]["preset"], "size": args.size, "frames": frames,
                                        "image_encoder": meta.get("image_encoder"),
                                        "object_loss": meta.get("object_loss"),  # policy train's report, if on
                                        "encoder_pretrain": pretrain_figures(meta["config"].get("encoder_weights")),
                                        "training_process_seconds": meta["seconds"],  # every process's, if resumed
                                        "resumed_at_step": meta.get("resumed_at_step"),
                                        "validation": meta.get("validation"),  # --heldout's loss per checkpoint
                                        "continued_from": continued_summary(meta),
                                        "policy_config": {k: v for k, v in meta["config"].items()
                                                          if k not in ("steps", "seed", "minutes")}})


def cells_in(args: argparse.Namespace) -> tuple[dict, dict, list[str]]:
    """The summaries under ``--cells-dir`` now: all of them by ``(task, cell)``, those current for the
    tasks' revisions and ``args.setting``, and one line per summary left out."""
    from r2rdreamer.policy.cells import current_cells, read_cells
    from r2rdreamer.sim.tasks import make_task

    found = read_cells(args.cells_dir)
    done, stale = current_cells(found, lambda task: make_task(task).revision, args.setting)
    return found, done, stale


def main() -> None:
    from r2rdreamer.policy.cells import retire
    from r2rdreamer.sim.tasks import TASKS, make_task

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="datasets and policy runs (not committed)")
    ap.add_argument("--cells-dir", type=Path, default=None,
                    help=f"the cell summaries (default: {CELLS_DIR} for {PROTOCOL_VARIANT}, else a sub-folder "
                         "named after the setting)")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--cells", default="1,1+aug,5,15,30")
    ap.add_argument("--num", type=int, default=200, help="augmented demos in the 1+aug cells")
    ap.add_argument("--steps", type=int, default=None, help="fewest training steps of a cell (default: the --variant's)")
    ap.add_argument("--min-epochs", type=float, default=5.0, help="fewest epochs of a cell's dataset")
    ap.add_argument("--batch", type=int, default=None,
                    help="the training batch, for the epoch count (default: the policy config's, else 8)")
    ap.add_argument("--preset", default=None, help="the policy preset (default: the --policy-config's, else cpu)")
    ap.add_argument("--policy-config", type=Path, default=None,
                    help="a PolicyTrainConfig YAML for every cell (EMA, LR schedule, overrides); steps and seed "
                         "come from the protocol")
    ap.add_argument("--size", default=None, help="the demos' image size (default: the --variant's)")
    ap.add_argument("--variant", default="long64",
                    help="the policy setting (a policy_presets.py variant; long64 passed L1 on pot_food): its "
                         "image size, steps, EMA, LR schedule and overrides; --policy-config replaces it")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, default=32, help="held-out configurations per cell (32 = the protocol)")
    ap.add_argument("--wan-checkpoint", type=Path, default=None,
                    help="the learned completion for 1+aug-wan (default: trained here on the task's source demo "
                         "at the policy's image resolution, _completion_cell.py)")
    ap.add_argument("--wan-steps", type=int, default=2707,
                    help="training steps of that completion when trained here (batch 2; the README's measured run)")
    ap.add_argument("--wan-pairs", type=int, default=240, help="its training pairs (17-frame clips) when trained here")
    ap.add_argument("--eval-workers", type=int, default=1, help="processes per evaluation (same outcomes for any)")
    ap.add_argument("--eval-batch", type=int, default=8,
                    help="trials per lockstep block in an evaluation (policy eval --batch; the cells before "
                         "2026-12-20 used 1: the same per-trial noise, other rounding)")
    ap.add_argument("--heldout", type=int, default=0,
                    help="record this many workspace demos per task with --seed + 1, which no cell trains on, and "
                         "log each new cell's denoising loss on them (policy train --val; a cell resumes only with "
                         "the same --heldout); 0: none")
    ap.add_argument("--table-only", action="store_true", help="rebuild the table and plots from the summaries")
    ap.add_argument("--plots", type=Path, default=None,
                    help="where the per-task success plots go (TASK_success.png; default: --out)")
    args = ap.parse_args()
    apply_variant(args)
    tasks, wanted = args.tasks.split(","), args.cells.split(",")
    for c in wanted:
        if c not in CELLS:
            raise InputError(f"unknown cell {c!r} ({', '.join(CELLS)})")
    found, done, stale = cells_in(args)
    for line in stale:
        print(line, flush=True)
    for key in [] if args.table_only else [(t, c) for t in tasks for c in wanted]:
        if key in found and found[key].extra.get("setting") != args.setting:
            raise InputError(f"{args.cells_dir / ('_'.join(key) + '.json')}: trained with another policy setting "
                             f"({found[key].extra.get('setting')!r}); give another --cells-dir")
    for task in [] if args.table_only else tasks:
        for cell in wanted:
            if (task, cell) in done:
                continue
            path = args.cells_dir / f"{task}_{cell}.json"
            if (task, cell) in found:  # an earlier revision's: kept under superseded/, never overwritten
                print(f"{task} {cell}: the earlier revision's summary moves to {retire(path)}", flush=True)
            summary = run_cell(task, cell, args.out, args)
            summary.write(path)
            done[task, cell] = summary
            print(f"{task} {cell}: {summary.successes}/{summary.trials} in {summary.seconds:.0f} s -> {path}",
                  flush=True)
    if not args.table_only:  # the folder again, with any cell another run finished meanwhile
        done = cells_in(args)[1]
    all_tasks = list(TASKS)
    print(f"\nDiffusion Policy, full success on the held-out configurations (from {args.cells_dir}):\n")
    print(table(done, all_tasks))
    print("\n" + ladder(done, all_tasks, preset_rows(PRESETS_ROWS, args.variant)))
    print("\nPer cell:\n" + details(done, all_tasks))
    for task in all_tasks:
        if any(t == task for t, _ in done):
            plot(done, task, (args.plots or args.out) / f"{task}_success.png")
    here = args.cells_dir.resolve()
    if CELLS_DIR.is_dir() and CELLS_DIR.resolve() in (here, *here.parents):  # the committed cells: all settings
        from policy_presets import VARIANTS

        diagnostic = {v for v, settings in VARIANTS.items() if settings.get("images") is False}
        print("\n" + across_settings(CELLS_DIR, PROTOCOL_VARIANT, all_tasks, lambda t: make_task(t).revision, diagnostic))


if __name__ == "__main__":
    try:
        main()
    except InputError as e:  # bad arguments, or a summary that cannot be read or moved: one line, nothing changed
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
