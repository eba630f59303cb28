"""``r2rdreamer sim record | replay | tasks``: the simulated testbed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

from r2rdreamer.augment.limits import check_disk, check_out_path, check_size
from r2rdreamer.commands.options import parse_size
from r2rdreamer.core.errors import InputError
from r2rdreamer.io import FORMATS, open_dataset, output_format, write_dataset
from r2rdreamer.io.base import atomic_output, check_output_path


def register(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="simulated tabletop: record source demos, replay and score episodes")
    sim_sub = sim.add_subparsers(dest="sim_command", required=True, parser_class=type(sim))

    p = sim_sub.add_parser("record", help="record scripted source demos")
    p.add_argument("--task", required=True)
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT of recorded frames")
    p.add_argument("--cameras", default="front", help="comma-separated: front, side, high, low")
    p.add_argument("--noise", type=float, nargs="?", const=1.0, default=None, metavar="STRENGTH",
                   help="RealSense-like depth noise and drop-out, STRENGTH times the default (1)")
    p.add_argument("--calibration-error", default=None, metavar="METRES,DEGREES[,FOCAL_PCT]",
                   help="state camera poses off by this translation and rotation, and focal lengths off by this "
                        "percentage (a miscalibrated rig; the true ones go to the provenance), e.g. 0.02,2,1")
    p.add_argument("--human", type=float, nargs="?", const=1.0, default=None, metavar="STRENGTH",
                   help="human-like demos: changing pace, pauses, tremor, corrective re-grasps (STRENGTH, default 1)")
    p.add_argument("--appearance", action="store_true",
                   help="an arm painted unlike its URDF model and light that changes over the episode")
    p.add_argument("--realistic", action="store_true",
                   help="every condition at once: --noise 1 --calibration-error 0.02,2,1 --human 1 --appearance "
                        "(an option given explicitly sets its own)")
    p.add_argument("--placement", choices=("source", "workspace"), default="source",
                   help="draw the objects in their source regions (default) or anywhere in the workspace")
    p.add_argument("--format", choices=FORMATS, default=None, help="default: lerobot (hdf5 for *.hdf5)")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(handler=run_record)

    p = sim_sub.add_parser("replay", help="replay episodes' actions in the simulator and report success")
    p.add_argument("dataset", type=Path)
    p.add_argument("--out", type=Path, required=True, help="report JSON")
    p.add_argument("--render", type=Path, default=None, help="also write ground-truth frames (folder format)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(handler=run_replay)

    p = sim_sub.add_parser("tasks", help="list the tasks, their source regions and evaluation sets")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=run_tasks)


def _calibration_error(text: str | None):
    from r2rdreamer.sim.noise import CalibrationError

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
        if len(values) not in (2, 3):
            raise ValueError
    except ValueError:
        raise InputError(f"expected METRES,DEGREES[,FOCAL_PCT] (e.g. 0.02,2,1), got {text!r}",
                         "--calibration-error") from None
    if min(values) < 0:
        raise InputError(f"must be >= 0, got {text!r}", "--calibration-error")
    return CalibrationError(*values)


def conditions(args: argparse.Namespace):
    """The ``Conditions`` of ``sim record``'s options (``--realistic`` fills the ones not given)."""
    from r2rdreamer.sim.appearance import Appearance
    from r2rdreamer.sim.conditions import Conditions
    from r2rdreamer.sim.human import HumanLike
    from r2rdreamer.sim.noise import DepthNoise

    base = Conditions.realistic() if args.realistic else Conditions()
    for name, value in (("--noise", args.noise), ("--human", args.human)):
        if value is not None and value < 0:
            raise InputError(f"strength must be >= 0, got {value}", name)
    return Conditions(
        noise=DepthNoise.of_strength(args.noise) if args.noise is not None else base.noise,
        calibration=_calibration_error(args.calibration_error) or base.calibration,
        human=HumanLike(strength=args.human) if args.human is not None else base.human,
        appearance=Appearance() if args.appearance else base.appearance)


def run_record(args: argparse.Namespace) -> int:
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import record_demos
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.sim.world import CAMERAS

    if args.episodes <= 0:
        raise InputError(f"must be positive, got {args.episodes}", "--episodes")
    task = make_task(args.task)
    known = {c.name: c for c in CAMERAS}
    names = [c.strip() for c in args.cameras.split(",") if c.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise InputError(f"unknown camera {unknown[0] if unknown else ''!r}; expected some of {sorted(known)}", "--cameras")
    recording = conditions(args)
    fmt = output_format(args.out, args.format)
    check_output_path(args.out, args.overwrite)
    size = parse_size(args.size)
    check_size(size, "--size")
    # a lower bound (one frame a demo): a count no disk could hold is refused before recording starts
    check_disk(args.out, 1, size, args.episodes * len(names), 1, False, "--episodes / --size")
    env = TabletopEnv(task, tuple(known[n] for n in names), size)
    failures: list = []
    quiet = args.quiet or not sys.stderr.isatty()
    with tqdm(total=args.episodes, unit="demo", disable=quiet, file=sys.stderr) as bar:
        def demos():
            for ep in record_demos(env, args.episodes, args.seed, recording, failures=failures,
                                  placement=args.placement):
                yield ep
                bar.update(1)

        n = write_dataset(demos(), args.out, fmt, overwrite=args.overwrite)
    print(f"recorded {n} {task.name} demos to {args.out} ({fmt}); expert failures skipped: {len(failures)}")
    return 0


def run_replay(args: argparse.Namespace) -> int:
    from r2rdreamer.sim.replay import Judge, report

    reader = open_dataset(args.dataset)
    for field, path in (("--out", args.out), ("--render", args.render)):
        if path is not None:
            check_out_path(path, args.dataset, field)
    if args.render is not None:
        check_output_path(args.render, overwrite=False)
    check_output_path(args.out, overwrite=True)
    judge = Judge()
    results = []
    quiet = args.quiet or not sys.stderr.isatty()

    def truths():
        for ep in tqdm(reader, total=len(reader), unit="episode", disable=quiet, file=sys.stderr):
            result, truth, store = judge.replay(ep, render=args.render is not None)
            results.append(result)
            if truth is None:
                continue
            try:
                yield truth
            finally:
                store.close()

    if args.render is not None:
        write_dataset(truths(), args.render, "folder")
    else:
        for _ in truths():
            pass
    summary = report(results)
    with atomic_output(args.out, overwrite=True) as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    print(f"replayed {summary['episodes']} episodes: success rate {summary['success_rate']:.3f} -> {args.out}")
    return 0


def run_tasks(args: argparse.Namespace) -> int:
    from r2rdreamer.sim.tasks import TASKS

    out = []
    for name, cls in TASKS.items():
        task = cls()
        evaluation = task.evaluation_set()
        out.append({
            "task": name, "instruction": task.instruction, "fps": task.fps, "revision": task.revision,
            "look_alikes": [list(g) for g in task.look_alikes()],
            "objects": [{"name": o.name, "label": o.label, "fixture": o.fixture,
                         "source_region": {"x": o.source.x, "y": o.source.y, "yaw": o.source.yaw},
                         "workspace": {"x": o.workspace.x, "y": o.workspace.y, "yaw": o.workspace.yaw}}
                        for o in task.objects],
            "evaluation_set": [{k: [round(float(v[0, 3]), 4), round(float(v[1, 3]), 4)] for k, v in poses.items()}
                               for poses in evaluation],
        })
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    for t in out:
        print(f"{t['task']}: {t['instruction']!r} at {t['fps']:g} Hz; {len(t['evaluation_set'])} evaluation configurations")
        for o in t["objects"]:
            r = o["source_region"]
            kind = "fixture" if o["fixture"] else "object"
            print(f"  {o['label']} {o['name']:<12} {kind:<8} source x {r['x']} y {r['y']} yaw {tuple(round(v, 2) for v in r['yaw'])}")
        for group in t["look_alikes"]:
            print(f"  look alike (named by world y, the smaller first): {', '.join(group)}")
    return 0


