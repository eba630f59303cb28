"""``r2rdreamer inspect`` and ``r2rdreamer convert``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path

from tqdm import tqdm

from r2rdreamer.augment.limits import check_out_path
from r2rdreamer.core.episode import Episode
from r2rdreamer.io import FORMATS, OUTPUT_FORMATS, DatasetReader, detect_format, output_format, write_dataset
from r2rdreamer.io import open_source as io_open_source
from r2rdreamer.io.summary import summarize


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inspect", help="summarise a dataset and check every frame")
    p.add_argument("dataset", type=Path)
    _source_options(p)
    p.add_argument("--quick", action="store_true", help="read metadata only; do not decode every frame")
    p.set_defaults(handler=run_inspect)

    p = sub.add_parser("convert", help="convert between LeRobot, robomimic HDF5 and folder datasets")
    p.add_argument("src", type=Path)
    p.add_argument("dst", type=Path)
    _source_options(p)
    p.add_argument("--format", choices=OUTPUT_FORMATS, default=None,
                   help="output format (default: hdf5 for *.hdf5/*.h5, else lerobot, i.e. v3.0; lerobot-v2.1 is the "
                        "layout openpi and GR00T read)")
    p.add_argument("--rgb-only", action="store_true", help="leave out the cameras' depth and masks")
    p.add_argument("--overwrite", action="store_true", help="replace DST if it exists")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=run_convert)


def _source_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--from-format", dest="from_format", choices=FORMATS, default=None,
                   help="source format (default: detected from the path)")
    p.add_argument("--calibration", type=Path, default=None,
                   help="YAML/JSON with camera calibration, robot and action layout (overrides the dataset's)")


def open_source(args: argparse.Namespace, path: Path) -> DatasetReader:
    """The dataset at ``path`` read with the command's ``--from-format`` and ``--calibration``."""
    return io_open_source(path, args.from_format, args.calibration)


def run_inspect(args: argparse.Namespace) -> int:
    reader = open_source(args, args.dataset)
    summary = summarize(reader, check_frames=not args.quick)
    print("\n".join(summary.lines()))
    return 0


def run_convert(args: argparse.Namespace) -> int:
    check_out_path(args.dst, args.src, "dst")
    reader = open_source(args, args.src)
    fmt = output_format(args.dst, args.format)
    if fmt == "lerobot-v2.1" and args.calibration is None and detect_format(args.src) == "lerobot":
        from r2rdreamer.io.lerobot_v21 import export_v21  # tables split, video packets copied: no re-encoding

        n = export_v21(args.src, args.dst, rgb_only=args.rgb_only, overwrite=args.overwrite)
        print(f"wrote {n} episodes to {args.dst} ({fmt})")
        return 0
    quiet = args.quiet or not sys.stderr.isatty()
    episodes = _progress(reader, quiet)
    if args.rgb_only:
        from r2rdreamer.io.lerobot_v21 import rgb_only_episode

        episodes = map(rgb_only_episode, episodes)
    n = write_dataset(episodes, args.dst, fmt, overwrite=args.overwrite)
    print(f"wrote {n} episodes to {args.dst} ({fmt})")
    return 0


def _progress(reader: DatasetReader, quiet: bool) -> Iterator[Episode]:
    with tqdm(total=len(reader), unit="episode", disable=quiet, file=sys.stderr) as bar:
        for ep in reader:
            yield ep
            bar.update(1)
