"""``r2rdreamer augment`` (source demos in, augmented dataset out) and ``r2rdreamer config``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from r2rdreamer import __version__
from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.commands.options import parse_size
from r2rdreamer.commands.plan import _indices
from r2rdreamer.completion.base import make_completion
from r2rdreamer.config import RunConfig, dump_run_config, load_run_config
from r2rdreamer.editing.sampling import REASONS
from r2rdreamer.errors import InputError, input_context
from r2rdreamer.pipeline import SourceResult, StageTimes, augment_source, augmented_id, check_source
from r2rdreamer.previews import placement_map, write_preview
from r2rdreamer.robot.model import robot_model
from r2rdreamer.runs import RunDir
from r2rdreamer.scene.source import SourceScene


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("augment", help="augment source demos into a dataset of edited demos")
    p.add_argument("src", type=Path)
    _source_options(p)
    p.add_argument("--out", type=Path, required=True, help="run directory (dataset/, previews/, augment_report.json)")
    p.add_argument("--num", type=int, default=10, help="augmented episodes per source episode")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", type=Path, default=None, help="run config (YAML/JSON; see `r2rdreamer config --dump`)")
    p.add_argument("--completion", default="classical", help="classical (CPU, default), none, or wan")
    p.add_argument("--workers", type=int, default=1, help="processes for planning")
    p.add_argument("--episodes", default=None, help="comma-separated source episode indices (default: all)")
    p.add_argument("--size", default=None, help="WIDTHxHEIGHT of the output video (default: the source's)")
    p.add_argument("--format", choices=("lerobot", "hdf5"), default=None, help="dataset format (default: lerobot)")
    p.add_argument("--save-control", action="store_true", help="also write the control video and hole mask")
    p.add_argument("--previews", type=int, default=None, help="preview videos per run (default 3)")
    p.add_argument("--urdf", type=Path, default=None, help="the arm's URDF, if the dataset's path is not valid here")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(handler=run_augment)

    p = sub.add_parser("config", help="print the default run config")
    p.add_argument("--dump", action="store_true", help="print the full default config with comments (YAML)")
    p.set_defaults(handler=run_config)


def run_config(args: argparse.Namespace) -> int:
    print(dump_run_config(), end="")
    return 0


def _config(args: argparse.Namespace) -> RunConfig:
    config = load_run_config(args.config)
    output = config.output
    if args.size is not None:
        output = dataclasses.replace(output, size=parse_size(args.size))
    if args.format is not None:
        output = dataclasses.replace(output, format=args.format)
    if args.save_control:
        output = dataclasses.replace(output, save_control=True)
    if args.previews is not None:
        if args.previews < 0:
            raise InputError("must be >= 0", "--previews")
        output = dataclasses.replace(output, previews=args.previews)
    return dataclasses.replace(config, output=output)


def run_augment(args: argparse.Namespace) -> int:
    if args.num < 1 or args.workers < 1:
        raise InputError("must be at least 1", "--num" if args.num < 1 else "--workers")
    config = _config(args)
    c = config.completion
    options = {"feather": c.feather, "inpaint_radius": c.inpaint_radius, "max_age": c.max_age}
    completion = make_completion(args.completion, **(options if args.completion == "classical" else {}))
    reader = open_source(args, args.src)
    indices = _indices(args.episodes, len(reader))
    for i in indices:  # every bad source is reported before anything is written
        check_source(reader.episode(i), config, f"{args.src}: episode {i}")
    key = {"source": str(args.src.resolve()), "episodes": indices, "num": args.num, "seed": args.seed,
           "completion": args.completion, "config": config.digest(), "tool_version": __version__}
    run = RunDir(args.out, key)
    if not run.open():
        print(f"{args.out} already holds this run's output ({run.dataset})")
        return 0
    quiet = args.quiet or not sys.stderr.isatty()
    times, results, produced_ids = StageTimes(), [], []
    t_start = time.perf_counter()
    with tqdm(total=len(indices) * args.num, unit="demo", disable=quiet, file=sys.stderr) as bar:
        for index in indices:
            ep = reader.episode(index)
            result = SourceResult(ep.episode_id)
            with input_context(f"{args.src}: episode {ep.episode_id}"):
                scene = SourceScene(ep, robot_model(ep.robot.description, args.urdf), config.camera)
            skip = frozenset(i for i in range(args.num) if run.staged(augmented_id(ep.episode_id, i)))
            previews = max(0, config.output.previews - len(produced_ids))
            plans = []
            for plan, episode, store in augment_source(scene, index, args.num, args.seed, completion, config, times,
                                                       result, args.workers, skip, previews):
                try:
                    t0 = time.perf_counter()
                    run.commit(episode)
                    t0 = times.add("write", t0)
                    if plan.augment_index < previews:
                        write_preview(run.previews / f"{episode.episode_id}.mp4", ep, scene.camera.name, plan, episode,
                                      store, ep.fps)
                        times.add("previews", t0)
                finally:
                    store.close()
                plans.append(plan)
                bar.update(1)
                bar.set_postfix(attempts=result.attempts + sum(r.attempts for r in results))
            bar.update(len(skip))
            if plans and result.source is not None:
                src = result.source
                pivots = {src.name(k): p for k, p in src.pivots.items()}
                table = config.editing.sampling.table or src.table
                placement_map(run.previews / f"placements_{ep.episode_id}.png", pivots, plans, table)
            produced_ids += [augmented_id(ep.episode_id, i) for i in range(args.num)
                             if run.staged(augmented_id(ep.episode_id, i))]
            result.produced = sum(run.staged(augmented_id(ep.episode_id, i)) for i in range(args.num))
            results.append(result)
    rejections = sum((r.rejections for r in results), Counter())
    report = {
        "requested": args.num * len(indices), "produced": len(produced_ids),
        "attempts": sum(r.attempts for r in results),
        "rejections": {r: rejections[r] for r in REASONS if rejections[r]},
        "failed_plans": {r.source_episode: r.failed for r in results if r.failed},
        "seconds": dict(times.seconds), "format": config.output.format, "completion": args.completion,
        "config": config.digest(), "episodes": produced_ids,
    }
    n = run.finish(produced_ids, config.output.format, report)
    print(f"wrote {n} augmented episodes ({report['requested']} requested, {report['attempts']} candidates) to "
          f"{run.dataset} in {time.perf_counter() - t_start:.0f} s; previews in {run.previews}; report {run.report}")
    return 0
