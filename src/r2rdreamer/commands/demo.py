"""``r2rdreamer demo``: the end-to-end path that exists today, on an embedded synthetic episode.

Writes a sample RGB-D episode as a LeRobot dataset, converts it to robomimic HDF5 and to the
folder format, and inspects each (every frame decoded and checked).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from r2rdreamer.errors import InputError
from r2rdreamer.io import open_dataset, write_dataset
from r2rdreamer.sample import sample_episode
from r2rdreamer.summary import summarize


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="write, convert and inspect a sample dataset")
    p.add_argument("--out", type=Path, default=Path("demo_output"))
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(handler=run_demo)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"expected WIDTHxHEIGHT, got {text!r}", "--size") from None
    if w <= 0 or h <= 0:
        raise InputError(f"size must be positive, got {text!r}", "--size")
    return w, h


def run_demo(args: argparse.Namespace) -> int:
    if args.episodes <= 0 or args.frames <= 0:
        raise InputError("--episodes and --frames must be positive")
    size = parse_size(args.size)
    out: Path = args.out
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    episodes = [sample_episode(args.frames, size, seed=args.seed + i, episode_id=f"episode_{i:06d}")
                for i in range(args.episodes)]
    targets = [(out / "sample_lerobot", "lerobot"), (out / "sample.hdf5", "hdf5"), (out / "sample_folder", "folder")]
    write_dataset(iter(episodes), targets[0][0], "lerobot")
    for path, fmt in targets[1:]:
        write_dataset(iter(open_dataset(targets[0][0])), path, fmt)
    for path, _ in targets:
        print("\n".join(summarize(open_dataset(path)).lines()))
        print()
    print(f"demo datasets written under {out.resolve()}")
    return 0
