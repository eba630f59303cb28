"""``r2rdreamer completion pairs`` (self-supervised training pairs from RGB-D demos) and
``r2rdreamer completion train`` (the learned completion model)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.commands.options import parse_size
from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.io.metadata import load_structured_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("completion", help="the learned completion model: training pairs and training")
    csub = p.add_subparsers(dest="completion_command", required=True, parser_class=type(p))
    q = csub.add_parser("pairs", help="write self-supervised training pairs from RGB-D demos with object masks")
    q.add_argument("src", type=Path)
    _source_options(q)
    q.add_argument("--out", type=Path, required=True)
    q.add_argument("--num", type=int, default=200)
    q.add_argument("--frames", type=int, default=17, help="clip length (1 + 4k)")
    q.add_argument("--size", default="64x48", help="WIDTHxHEIGHT of the pairs")
    q.add_argument("--projection-share", type=float, default=0.5, help="share of projection-consistent pairs")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--previews", type=int, default=3)
    q.set_defaults(handler=run_pairs)
    t = csub.add_parser("train", help="train (or resume) the controlled video model on pairs")
    t.add_argument("--config", type=Path, default=None, help="YAML/JSON TrainConfig (keys: see docs/completion.md)")
    t.add_argument("--pairs", default=None)
    t.add_argument("--out", default=None)
    t.add_argument("--steps", type=int, default=None)
    t.add_argument("--minutes", type=float, default=None)
    t.set_defaults(handler=run_train)


def run_pairs(args: argparse.Namespace) -> int:
    from r2rdreamer.completion.wan.pairs import PairConfig, write_pairs
    from r2rdreamer.robot.model import robot_model
    from r2rdreamer.scene.source import SourceScene

    if args.num < 1:
        raise InputError("must be at least 1", "--num")
    if args.frames < 1 or (args.frames - 1) % 4:
        raise InputError("must be 1 + 4k (Wan's causal VAE groups 4 frames after the first)", "--frames")
    if args.out.exists():
        raise InputError("already exists", str(args.out))
    reader = open_source(args, args.src)
    scenes = []
    for i in range(len(reader)):
        ep = reader.episode(i)
        with input_context(f"{args.src}: episode {ep.episode_id}"):
            cam = next(iter(ep.cameras.values()))
            if cam.masks is None or cam.depth is None or not ep.object_names:
                raise InputError("needs depth and object masks", "cameras")
            if ep.num_frames < args.frames:
                raise InputError(f"has {ep.num_frames} frames, a clip needs {args.frames}", "frames")
            scenes.append(SourceScene(ep, robot_model(ep.robot.description)))
    config = PairConfig(frames=args.frames, size=parse_size(args.size), projection_share=args.projection_share)
    tmp = args.out.with_name(f".{args.out.name}.partial")
    index = write_pairs(scenes, tmp, args.num, args.seed, config, args.previews)
    tmp.rename(args.out)
    kinds = {k: sum(e["kind"] == k for e in index["pairs"]) for k in ("projection", "drop")}
    print(f"wrote {args.num} pairs ({kinds['projection']} projection-consistent, {kinds['drop']} object-drop) "
          f"to {args.out}")
    return 0


def run_train(args: argparse.Namespace) -> int:
    from r2rdreamer.completion.wan.train import TrainConfig, train

    data = load_structured_file(args.config) if args.config else {}
    with input_context(args.config or "train config"):
        config = from_mapping(TrainConfig, data, "")
    given = {k: getattr(args, k) for k in ("pairs", "out", "steps", "minutes") if getattr(args, k) is not None}
    config = dataclasses.replace(config, **given)
    if not config.pairs or not config.out:
        raise InputError("give pairs and out (--pairs / --out or in the config)", "train config")
    cm = train(config)
    print(f"trained to step {cm.step}; checkpoint {Path(config.out) / 'checkpoint'}, loss curve "
          f"{Path(config.out) / 'loss.png'}")
    return 0
