"""``r2rdreamer augment`` (source demos in, augmented dataset out) and ``r2rdreamer config``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from r2rdreamer.augment.config import RunConfig, dump_run_config, load_run_config
from r2rdreamer.commands.dataset import _source_options
from r2rdreamer.commands.options import parse_episodes, parse_size
from r2rdreamer.core.errors import InputError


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
    p.add_argument("--ray", nargs="?", const="auto", default=None, metavar="ADDRESS",
                   help="run the jobs on a Ray cluster (default address auto: a running one, else a local one; "
                        "the run directory must be on storage every node reaches; see docs/scale.md)")
    p.add_argument("--episodes", default=None, help="comma-separated source episode indices (default: all)")
    p.add_argument("--size", default=None, help="WIDTHxHEIGHT of the output video (default: the source's)")
    p.add_argument("--format", choices=("lerobot", "lerobot-v2.1", "hdf5"), default=None,
                   help="dataset format (default: lerobot, v3.0; lerobot-v2.1 for openpi / GR00T)")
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
    from r2rdreamer.augment import augment

    config = _config(args)
    episodes = parse_episodes(args.episodes)
    result = augment(args.src, args.out, num=args.num, seed=args.seed, config=config, completion=args.completion,
                     workers=args.workers, episodes=episodes, from_format=args.from_format,
                     calibration=args.calibration, urdf=args.urdf, prompts=args.prompts,
                     progress=not args.quiet and sys.stderr.isatty(), ray=args.ray)
    if result.reused:
        print(f"{args.out} already holds this run's output ({result.dataset})")
        return 0
    r = result.report
    print(f"wrote {r['produced']} augmented episodes ({r['requested']} requested, {r['attempts']} candidates) to "
          f"{result.dataset} in {result.seconds:.0f} s; previews in {result.previews}; report {result.report_path}")
    return 0

