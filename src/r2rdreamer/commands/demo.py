"""``r2rdreamer demo``: the end-to-end path that exists today, on the embedded simulated task.

Records source demos of a default task in the simulator (LeRobot dataset with RGB, depth,
masks, calibration, joints, EE poses, gripper, actions, language), inspects the dataset
(every frame decoded and checked) and replays it in the simulator as the judge.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from r2rdreamer.commands.options import parse_size
from r2rdreamer.errors import InputError
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.summary import summarize

DEFAULT_TASK = "pot_food"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="record, inspect and replay a simulated source demo")
    p.add_argument("--out", type=Path, default=Path("demo_output"))
    p.add_argument("--task", default=DEFAULT_TASK)
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import record_demos
    from r2rdreamer.sim.replay import Judge, report
    from r2rdreamer.sim.tasks import make_task

    if args.episodes <= 0:
        raise InputError(f"must be positive, got {args.episodes}", "--episodes")
    task = make_task(args.task)
    size = parse_size(args.size)
    out: Path = args.out
    if out.exists():
        shutil.rmtree(out)
    source = out / f"{task.name}_source"
    env = TabletopEnv(task, size=size)
    n = write_dataset(record_demos(env, args.episodes, args.seed), source, "lerobot")
    env.close()
    print(f"recorded {n} {task.name} source demo(s) -> {source}\n")
    reader = open_dataset(source)
    print("\n".join(summarize(reader).lines()) + "\n")
    judge = Judge()
    summary = report([judge.replay(ep)[0] for ep in reader])
    (out / "replay_report.json").write_text(json.dumps(summary, indent=1))
    print(f"replayed in the simulator: success rate {summary['success_rate']:.2f} -> {out / 'replay_report.json'}")
    print(f"demo output under {out.resolve()}")
    return 0
