"""``r2rdreamer plan``: parse source demos and draw co-edit plans, without rendering anything.

Prints each episode's skill/motion parse (to check against the video) and a summary of the
plans drawn from it; ``--out`` writes the plans' provenance (transforms, segments, robot
start, camera, rejections) as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from contextlib import ExitStack
from pathlib import Path

from r2rdreamer.augment.limits import check_out_path
from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.commands.options import parse_episodes
from r2rdreamer.augment.config import load_run_config
from r2rdreamer.editing.diagnose import REASONS, advice
from r2rdreamer.editing.sampling import PlanFailure
from r2rdreamer.editing.segments import format_table
from r2rdreamer.editing.session import plan_many
from r2rdreamer.editing.source import EditSource
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.io.base import atomic_output
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene

def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="parse source demos and draw co-edit plans (no rendering)")
    p.add_argument("src", type=Path)
    _source_options(p)
    p.add_argument("--num", type=int, default=10, help="plans per source episode")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", type=Path, default=None, help="run config (YAML/JSON; its 'editing' section applies)")
    p.add_argument("--episodes", default=None, help="comma-separated episode indices (default: all)")
    p.add_argument("--camera", default=None, help="camera to lift (default: the first)")
    p.add_argument("--urdf", type=Path, default=None, help="the arm's URDF, if the dataset's path is not valid here")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--ray", nargs="?", const="auto", default=None, metavar="ADDRESS",
                   help="draw the plans as tasks on a Ray cluster (default address auto: a running one, else a "
                        "local one; see docs/scale.md); the plans are the same as a local run's")
    p.add_argument("--out", type=Path, default=None, help="write the plans as JSON")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(handler=run_plan)


def run_plan(args: argparse.Namespace) -> int:
    if args.num < 1 or args.workers < 1:
        raise InputError("must be at least 1", "--num" if args.num < 1 else "--workers")
    config = load_run_config(args.config).editing
    reader = open_source(args, args.src)
    if args.out is not None:
        check_out_path(args.out, args.src)
    if args.out is not None and args.out.exists() and not args.overwrite:
        raise InputError("output already exists (pass --overwrite to replace it)", str(args.out))
    with ExitStack() as stack:
        draw = _planner(args, config, stack)
        return _plan_all(args, config, reader, draw)


def _planner(args: argparse.Namespace, config, stack: ExitStack):
    """How one source's plans are drawn: local processes (``--workers``), or Ray tasks
    (``--ray``; connected here, disconnected when ``stack`` closes)."""
    if args.ray is None:
        return lambda source, robot, index: plan_many(source, robot, config, args.seed, index, args.num, args.workers)
    from r2rdreamer.augment.distributed import connect, plan_many_ray, shutdown

    if connect(args.ray):
        stack.callback(shutdown)
    return lambda source, robot, index: plan_many_ray(source, robot, config, args.seed, index, args.num)


def _plan_all(args: argparse.Namespace, config, reader, draw) -> int:
    rows, rejections, failed = [], Counter(), 0
    for index in parse_episodes(args.episodes, len(reader)):
        details: Counter[str] = Counter()
        ep = reader.episode(index)
        with input_context(f"{args.src}: episode {ep.episode_id}"):
            scene = SourceScene(ep, robot_model(ep.robot.description, args.urdf), args.camera)
            source = EditSource.from_scene(scene, config)
            plans = draw(source, scene.robot, index)
        print(f"episode {ep.episode_id} ({ep.num_frames} frames)\n{format_table(list(source.segments), ep.object_names)}")
        for line in source.order_warnings(config.sampling):
            print(f"  warning: {line}")
        for p in plans:
            rejections.update(p.rejections)
            details.update(p.details)
            if isinstance(p, PlanFailure):
                failed += 1
                print(f"  plan {p.augment_index}: none feasible in {p.attempts} candidates {p.rejections}")
                rows.append({"source_episode": ep.episode_id, "augment_index": p.augment_index, "failed": True,
                             "attempts": p.attempts, "rejections": p.rejections})
            else:
                print(f"  plan {p.augment_index}: {p.num_frames} frames, found after {p.attempts} candidate(s)")
                rows.append(p.to_dict())
        made = sum(not isinstance(p, PlanFailure) for p in plans)
        if details and (made < len(plans) or sum(p.attempts for p in plans) > 2 * len(plans)):
            print(f"  {made} of {len(plans)} plans; why candidates were rejected, commonest first:")
            for line in advice(details):
                print(f"    {line}")
    counts = ", ".join(f"{r} {rejections[r]}" for r in REASONS if rejections[r]) or "none"
    print(f"{len(rows) - failed} plans, {failed} without a feasible candidate; rejected candidates: {counts}")
    if args.out is not None:
        with atomic_output(args.out, overwrite=True) as tmp:
            tmp.write_text(json.dumps({"seed": args.seed, "plans": rows}, indent=1))
        print(f"wrote {args.out}", file=sys.stderr)
    return 0
