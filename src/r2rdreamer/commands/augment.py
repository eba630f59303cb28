"""``r2rdreamer augment`` (source demos in, augmented dataset out) and ``r2rdreamer config``."""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import shutil
import sys
import time
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from r2rdreamer import __version__
from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.commands.options import parse_size
from r2rdreamer.commands.plan import _indices
from r2rdreamer.completion.base import completion_from_config
from r2rdreamer.config import RunConfig, dump_run_config, load_run_config
from r2rdreamer.editing.diagnose import REASONS, advice
from r2rdreamer.errors import InputError, input_context
from r2rdreamer.jobs import JobResult, SourceSpec, run_jobs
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
    p.add_argument("--completion-checkpoint", type=Path, default=None,
                   help="the wan backend's checkpoint folder (overrides completion.wan.checkpoint)")
    p.add_argument("--workers", type=int, default=1, help="processes (each prepares the source and renders demos)")
    p.add_argument("--episodes", default=None, help="comma-separated source episode indices (default: all)")
    p.add_argument("--size", default=None, help="WIDTHxHEIGHT of the output video (default: the source's)")
    p.add_argument("--format", choices=("lerobot", "hdf5"), default=None, help="dataset format (default: lerobot)")
    p.add_argument("--save-control", action="store_true", help="also write the control video and hole mask")
    p.add_argument("--previews", type=int, default=None, help="preview videos per run (default 3)")
    p.add_argument("--urdf", type=Path, default=None, help="the arm's URDF, if the dataset's path is not valid here")
    p.add_argument("--prompts", type=Path, default=None,
                   help="segment the source first from this prompts file (flow tracker; see docs/perception.md)")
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
    completion = config.completion
    if args.completion_checkpoint is not None:
        wan = dataclasses.replace(completion.wan, checkpoint=str(args.completion_checkpoint.resolve()))
        completion = dataclasses.replace(completion, wan=wan)
    return dataclasses.replace(config, output=output, completion=completion)


def run_augment(args: argparse.Namespace) -> int:
    if args.num < 1 or args.workers < 1:
        raise InputError("must be at least 1", "--num" if args.num < 1 else "--workers")
    config = _config(args)
    completion_from_config(args.completion, config.completion)  # a bad backend is refused before anything is written
    reader = open_source(args, args.src)
    key_source = {"source": str(args.src.resolve())}
    if args.prompts is not None:  # the source gets its masks first, next to the run directory
        from r2rdreamer.commands.segment import segment_dataset

        key_source["prompts"] = hashlib.sha256(args.prompts.read_bytes()).hexdigest() if args.prompts.is_file() else ""
        masked = args.out.parent / f".{args.out.name}.source-{key_source['prompts'][:12]}"
        args.src = segment_dataset(args.src, reader, args.prompts, masked, quiet=args.quiet)
        args.from_format = None
        reader = open_source(args, args.src)
    indices = _indices(args.episodes, len(reader))
    for i in indices:  # every bad source is reported before anything is written
        check_source(reader.episode(i), config, f"{args.src}: episode {i}")
    key = {**key_source, "episodes": indices, "num": args.num, "seed": args.seed,
           "completion": args.completion, "config": config.digest(), "tool_version": __version__}
    run = RunDir(args.out, key, config.output.format)
    if not run.open():
        _check_produced(run.finished_report(), run)
        print(f"{args.out} already holds this run's output ({run.dataset})")
        return 0
    quiet = args.quiet or not sys.stderr.isatty()
    t_start = time.perf_counter()
    results: list[JobResult] = []
    attempts = 0
    with tqdm(total=len(indices) * args.num, unit="demo", disable=quiet, file=sys.stderr) as bar:
        for index in indices:
            ep_id = reader.episode(index).episode_id
            todo = [i for i in range(args.num) if run.recorded(augmented_id(ep_id, i)) is None]
            bar.update(args.num - len(todo))
            spec = SourceSpec(str(args.src), args.from_format, str(args.calibration) if args.calibration else None,
                              index, str(args.urdf) if args.urdf else None, config, args.completion, args.seed,
                              str(args.out), run.key,
                              max(0, config.output.previews - sum(r.episode_id is not None for r in results)))
            with input_context(f"{args.src}: episode {ep_id}"):
                for r in run_jobs(spec, todo, args.workers):
                    attempts += r.attempts
                    bar.update(1)
                    bar.set_postfix(attempts=attempts)
            # every job of this source: this invocation's and those an interrupted one finished
            done = [JobResult.from_dict(run.recorded(augmented_id(ep_id, i))) for i in range(args.num)]
            placements = [r.placement for r in done if r.episode_id is not None]
            if placements:
                placement_map(run.previews / f"placements_{ep_id}.png", done[0].pivots, placements, done[0].table)
            results += [dataclasses.replace(r, source=ep_id) for r in done]
    report = _report(args, config, results)
    n = run.finish(report["episodes"], report)
    _check_produced(report, run)
    if args.prompts is not None:
        shutil.rmtree(args.src, ignore_errors=True)  # the masked source is rebuilt from the prompts if asked again
    print(f"wrote {n} augmented episodes ({report['requested']} requested, {report['attempts']} candidates) to "
          f"{run.dataset} in {time.perf_counter() - t_start:.0f} s; previews in {run.previews}; report {run.report}")
    return 0


def _report(args: argparse.Namespace, config: RunConfig, results: list[JobResult]) -> dict:
    """The run summary over every job (``results`` in source, augment-index order)."""
    seconds, rejections, details, failed = Counter(), Counter(), Counter(), {}
    per_source: dict[str, dict] = {}
    for r in results:
        seconds.update(r.seconds)
        rejections.update(r.rejections)
        details.update(r.details)
        src = per_source.setdefault(r.source, {"requested": 0, "produced": 0, "attempts": 0, "rejections": Counter(),
                                               "details": Counter()})
        src["requested"] += 1
        src["produced"] += r.episode_id is not None
        src["attempts"] += r.attempts
        src["rejections"].update(r.rejections)
        src["details"].update(r.details)
        if r.episode_id is None:
            failed.setdefault(r.source, []).append({"augment_index": r.augment_index, "attempts": r.attempts,
                                                   "rejections": r.rejections})
    produced = [r.episode_id for r in results if r.episode_id is not None]
    return {
        "requested": len(results), "produced": len(produced), "attempts": sum(r.attempts for r in results),
        "rejections": {r: rejections[r] for r in REASONS if rejections[r]}, "advice": advice(details),
        "per_source": {k: {**v, "rejections": {r: v["rejections"][r] for r in REASONS if v["rejections"][r]},
                           "details": dict(v["details"].most_common()), "advice": advice(v["details"])}
                       for k, v in per_source.items()},
        "failed_plans": failed,
        "seconds": dict(seconds), "workers": args.workers, "format": config.output.format, "completion": args.completion,
        "config": config.digest(), "episodes": produced,
    }


def _check_produced(report: dict, run: RunDir) -> None:
    """A run that produced nothing is refused (exit 2), its report kept for the diagnosis."""
    if report.get("produced") == 0:
        counts = ", ".join(f"{k} {v}" for k, v in report.get("rejections", {}).items()) or "none"
        first = (report.get("advice") or ["widen or loosen editing.sampling"])[0]
        raise InputError(f"no feasible plan in {report.get('attempts', 0)} candidates (rejections: {counts}); commonest: "
                         f"{first}; see {run.report}", str(run.root))
