"""``r2rdreamer segment``: object masks for a dataset from a prompts file (or the first frame
with a pixel grid to write the prompts from)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.augment.limits import check_out_path
from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.core.errors import InputError
from r2rdreamer.io import FORMATS, write_dataset
from r2rdreamer.perception import BACKENDS, make_segmenter
from r2rdreamer.perception.dataset import SegmentOptions, segmented
from r2rdreamer.perception.prompts import grid_image, load_prompts
from r2rdreamer.perception.quality import IoUReport
from r2rdreamer.utils.images import write_image


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("segment", help="object masks from prompts (points / boxes / masks), tracked through each "
                                       "episode")
    p.add_argument("src", type=Path)
    _source_options(p)
    p.add_argument("--prompts", type=Path, default=None, help="prompts YAML (see docs/perception.md)")
    p.add_argument("--out", type=Path, default=None, help="the new dataset, with the masks")
    p.add_argument("--format", choices=FORMATS, default=None, help="output format (default: the source's)")
    p.add_argument("--backend", choices=BACKENDS, default="flow")
    p.add_argument("--sam2-checkpoint", type=Path, default=None, help="sam2: the checkpoint (.pt)")
    p.add_argument("--sam2-config", default="sam2_hiera_t.yaml", help="sam2: the model config (sam2_hiera_t/s/b+/l.yaml)")
    p.add_argument("--camera", default=None, help="the camera to segment (default: the prompts' or the first)")
    p.add_argument("--preview", type=Path, default=None, help="write overlay videos (one mp4 per episode) here")
    p.add_argument("--truth", action="store_true", help="score against the source's own masks (simulator data)")
    p.add_argument("--report", type=Path, default=None, help="with --truth: write the IoU report (JSON) here")
    p.add_argument("--first-frame", type=Path, default=None, help="write the first frame with a pixel grid (PNG)")
    p.add_argument("--episode", type=int, default=0, help="with --first-frame: which episode")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(handler=run_segment)


def run_segment(args: argparse.Namespace) -> int:
    if args.first_frame is not None:
        return _first_frame(args, open_source(args, args.src))
    if args.prompts is None and args.backend != "given":
        raise InputError("give --prompts (or --first-frame OUT.png to see the pixel grid first)", "--prompts")
    if args.out is None and not args.truth:
        raise InputError("give --out (the dataset to write) or --truth (score only)", "--out")
    if args.out is not None:
        check_out_path(args.out, args.src)
    if args.out is not None and args.out.exists() and not args.overwrite:
        raise InputError("already exists (use --overwrite)", str(args.out))
    if args.report is not None and not args.truth:
        raise InputError("needs --truth", "--report")
    prompts = load_prompts(args.prompts) if args.prompts else None
    options = {"checkpoint": args.sam2_checkpoint, "config": args.sam2_config} if args.backend == "sam2" else {}
    segmenter = make_segmenter(args.backend, **options)
    reader = open_source(args, args.src)
    scratch = args.out.parent / f".{args.out.name}.segment" if args.out else None
    reports: dict[str, IoUReport] = {}
    options = SegmentOptions(str(args.src), args.camera, args.truth, args.preview, args.quiet)
    episodes = segmented(options, reader, segmenter, prompts, scratch, reports)
    if args.out is not None:
        fmt = args.format or reader.format_name
        n = write_dataset(episodes, args.out, fmt, overwrite=args.overwrite)
        print(f"wrote {n} episodes with masks to {args.out} ({fmt})")
    else:
        for _ in episodes:
            pass
    if args.truth:
        _print_truth(reports, args.report)
    return 0


def _print_truth(reports: dict[str, IoUReport], path: Path | None) -> None:
    for ep_id, report in reports.items():
        print(f"\n{ep_id}: IoU against the dataset's masks")
        print("\n".join(report.lines()))
    overall = float(np.mean([r.mean() for r in reports.values()])) if reports else float("nan")
    print(f"\nmean IoU over {len(reports)} episodes: {overall:.3f}")
    if path is not None:
        data = {"mean": round(overall, 4), "episodes": {k: r.to_dict() for k, r in reports.items()}}
        path.write_text(json.dumps(data, indent=1))


def _first_frame(args, reader) -> int:
    if not 0 <= args.episode < len(reader):
        raise InputError(f"the dataset has episodes 0..{len(reader) - 1}", "--episode")
    ep = reader.episode(args.episode)
    camera = args.camera or next(iter(ep.cameras))
    if camera not in ep.cameras:
        raise InputError(f"no camera {camera!r} (have {sorted(ep.cameras)})", "--camera")
    image = grid_image(np.asarray(ep.cameras[camera].rgb[0]))
    args.first_frame.parent.mkdir(parents=True, exist_ok=True)
    if not write_image(args.first_frame, cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise InputError("cannot write the image (use a .png path)", str(args.first_frame))
    w, h = ep.cameras[camera].image_size
    print(f"wrote {args.first_frame}: {ep.episode_id} camera {camera}, frame 0 ({w}x{h} px, grid in pixels)")
    return 0
