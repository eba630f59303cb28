"""``r2rdreamer demo``: the main job on the embedded simulated task.

Records a source demo of a default task in the simulator (LeRobot dataset with RGB, depth,
masks, calibration, joints, EE poses, gripper, actions, language), augments it into a few
edited demos with the classical completion backend (dataset, previews, report), and replays
the augmented demos in the simulator as the judge.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
from pathlib import Path

from r2rdreamer.augment.config import RunConfig
from r2rdreamer.augment.limits import check_disk, check_size
from r2rdreamer.commands.options import parse_size
from r2rdreamer.core.errors import InputError
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.io.summary import summarize

DEFAULT_TASK = "pot_food"
MARKER = ".r2rdreamer-demo"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="record a simulated source demo, augment it, judge the result in the simulator")
    p.add_argument("--out", type=Path, default=Path("demo_output"))
    p.add_argument("--task", default=DEFAULT_TASK)
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num", type=int, default=4, help="augmented demos per source demo")
    p.set_defaults(handler=run_demo)


def prepare_out(out: Path) -> None:
    """Make ``out`` for a fresh demo. A folder an earlier ``demo`` made (it holds ``MARKER``) is
    replaced; any other non-empty folder, or a file, is refused (exit 2) and left as it is."""
    if out.exists():
        if not out.is_dir():
            raise InputError("exists and is not a directory", str(out))
        if any(out.iterdir()):
            if not (out / MARKER).is_file():
                raise InputError("is a non-empty directory that `r2rdreamer demo` did not make; pass an empty or new "
                                 "--out", str(out))
            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("made by `r2rdreamer demo`; the next demo with this --out replaces this folder\n")


def run_demo(args: argparse.Namespace) -> int:
    from r2rdreamer.sim.tasks import make_task

    if args.episodes <= 0:
        raise InputError(f"must be positive, got {args.episodes}", "--episodes")
    if args.num < 1:
        raise InputError(f"must be at least 1, got {args.num}", "--num")
    task = make_task(args.task)
    size = parse_size(args.size)
    out: Path = args.out
    check_size(size, "--size")
    # a lower bound (one frame a demo): a count no disk could hold is refused before recording
    check_disk(out, 1, size, args.num * args.episodes, 1, RunConfig().output.save_control)
    existed = out.is_dir()
    prepare_out(out)
    try:
        return _run(args, task, size, out)
    except BaseException:  # a demo folder is whole or empty: never half-written
        shutil.rmtree(out, ignore_errors=True)
        if existed:
            out.mkdir()
        raise


def _run(args: argparse.Namespace, task, size: tuple[int, int], out: Path) -> int:
    from r2rdreamer.augment import augment
    from r2rdreamer.augment.html import write_html_report
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import record_demos
    from r2rdreamer.sim.replay import Judge, report

    source = out / f"{task.name}_source"
    env = TabletopEnv(task, size=size)
    n = write_dataset(record_demos(env, args.episodes, args.seed), source, "lerobot")
    env.close()
    print(f"recorded {n} {task.name} source demo(s) -> {source}\n")
    reader = open_dataset(source)
    print("\n".join(summarize(reader).lines()) + "\n")
    augmented = out / "augmented"
    config = RunConfig()
    config = dataclasses.replace(config, output=dataclasses.replace(config.output, previews=args.num))
    result = augment(source, augmented, num=args.num, seed=args.seed, config=config, progress=sys.stderr.isatty())
    r = result.report
    print(f"augmented: {r['produced']} demos ({r['requested']} requested, {r['attempts']} candidates) in "
          f"{result.seconds:.0f} s")
    judge = Judge()
    summary = report([judge.replay(ep)[0] for ep in open_dataset(augmented / "dataset")])
    (out / "replay_report.json").write_text(json.dumps(summary, indent=1))
    page = write_html_report(augmented, out / "replay_report.json")  # now with each episode's verdict
    print(f"\naugmented demos replayed in the simulator: success rate {summary['success_rate']:.2f} "
          f"({summary['successes']}/{summary['episodes']}) -> {out / 'replay_report.json'}; look at the run: {page}")
    print(f"source demo:       {source.resolve()}")
    print(f"augmented dataset: {(augmented / 'dataset').resolve()} (LeRobot)")
    print(f"previews:          {(augmented / 'previews').resolve()}")
    print(f"run report:        {(augmented / 'augment_report.json').resolve()}")
    return 0
