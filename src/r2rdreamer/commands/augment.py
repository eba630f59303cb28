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
from r2rdreamer.jobs import SourceSpec, run_jobs
from r2rdreamer.pipeline import augmented_id, check_source
from r2rdreamer.previews import placement_map
from r2rdreamer.runs import RunDir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("augment", help="augment source demos into a dataset of edited demos")
    p.add_argument("src", type=Path)
    _source_options(p)
    p.add_argument("--out", type=Path, required=True, help="run directory (dataset/, previews/, augment_report.json)")
    p.add_argument("--num", type=int, default=10, help="augmented episodes per source episode")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", type=Path, default=None, help="run config (YAML/JSON; see `r2rdreamer config --dump`)")
    p.add_argument("--completion", default="classical", help="classical (CPU, default), none, or wan")
    p.add_argument("--workers", type=int, default=1, help="processes (each prepares the source and renders demos)")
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
    make_completion(args.completion)  # an unknown backend is refused before anything is written
    reader = open_source(args, args.src)
    indices = _indices(args.episodes, len(reader))
    for i in indices:  # every bad source is reported before anything is written
        check_source(reader.episode(i), config, f"{args.src}: episode {i}")
    key = {"source": str(args.src.resolve()), "episodes": indices, "num": args.num, "seed": args.seed,
           "completion": args.completion, "config": config.digest(), "tool_version": __version__}
    run = RunDir(args.out, key, config.output.format)
    if not run.open():
        print(f"{args.out} already holds this run's output ({run.dataset})")
        return 0
    quiet = args.quiet or not sys.stderr.isatty()
    seconds, rejections, failed, produced_ids, attempts = Counter(), Counter(), {}, [], 0
    t_start = time.perf_counter()
    with tqdm(total=len(indices) * args.num, unit="demo", disable=quiet, file=sys.stderr) as bar:
        for index in indices:
            ep_id = reader.episode(index).episode_id
            todo = [i for i in range(args.num) if not run.staged(augmented_id(ep_id, i))]
            bar.update(args.num - len(todo))
            spec = SourceSpec(str(args.src), args.from_format, str(args.calibration) if args.calibration else None,
                              index, str(args.urdf) if args.urdf else None, config, args.completion, args.seed,
                              str(args.out), run.key, max(0, config.output.previews - len(produced_ids)))
            placements, pivots, table = [], {}, None
            with input_context(f"{args.src}: episode {ep_id}"):
                for r in run_jobs(spec, todo, args.workers):
                    attempts += r.attempts
                    rejections.update(r.rejections)
                    seconds.update(r.seconds)
                    pivots, table = r.pivots, r.table
                    if r.episode_id is None:
                        failed.setdefault(ep_id, []).append({"augment_index": r.augment_index, "attempts": r.attempts,
                                                            "rejections": r.rejections})
                    else:
                        placements.append(r.placement)
                    bar.update(1)
                    bar.set_postfix(attempts=attempts)
            if placements:
                placement_map(run.previews / f"placements_{ep_id}.png", pivots, placements, table)
            produced_ids += [augmented_id(ep_id, i) for i in range(args.num) if run.staged(augmented_id(ep_id, i))]
    report = {
        "requested": args.num * len(indices), "produced": len(produced_ids), "attempts": attempts,
        "rejections": {r: rejections[r] for r in REASONS if rejections[r]}, "failed_plans": failed,
        "seconds": dict(seconds), "workers": args.workers, "format": config.output.format, "completion": args.completion,
        "config": config.digest(), "episodes": produced_ids,
    }
    n = run.finish(produced_ids, report)
    print(f"wrote {n} augmented episodes ({report['requested']} requested, {report['attempts']} candidates) to "
          f"{run.dataset} in {time.perf_counter() - t_start:.0f} s; previews in {run.previews}; report {run.report}")
    return 0
