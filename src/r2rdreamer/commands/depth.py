"""``r2rdreamer depth``: a dataset with repaired or estimated depth for one camera.

``--fill-holes`` fills small drop-outs of the measured depth (``perception.depth.fill_holes``);
``--estimate MODEL_DIR`` replaces it (or gives a camera without depth one) with a monocular
model's output aligned to metric per frame on the robot's rendered depth, and prints the
alignment's residual per episode.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from r2rdreamer.augment.limits import check_out_path
from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.frames import LoaderFrames
from r2rdreamer.io import FORMATS, write_dataset
from r2rdreamer.perception.depth import SPACES, DepthEstimator, align_to_robot, fill_holes
from r2rdreamer.perception.video import VideoInput


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("depth", help="fill depth drop-outs, or estimate metric depth with a monocular model")
    p.add_argument("src", type=Path)
    _source_options(p)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--format", choices=FORMATS, default=None, help="output format (default: the source's)")
    p.add_argument("--camera", default=None, help="default: the first camera")
    p.add_argument("--fill-holes", action="store_true", help="fill small holes of the measured depth")
    p.add_argument("--max-hole", type=int, default=None, help="largest hole filled, px (default: 1/2000 of the image)")
    p.add_argument("--estimate", type=Path, default=None, help="a depth-estimation model folder (transformers)")
    p.add_argument("--space", choices=SPACES, default="disparity",
                   help="what the model's output is affine in (relative models: disparity)")
    p.add_argument("--device", default="auto")
    p.add_argument("--report", type=Path, default=None, help="write the per-frame alignment (JSON) here")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(handler=run_depth)


def run_depth(args: argparse.Namespace) -> int:
    if args.fill_holes == (args.estimate is not None):
        raise InputError("give exactly one of --fill-holes and --estimate MODEL_DIR", "depth")
    if args.max_hole is not None and args.max_hole < 1:
        raise InputError(f"must be at least 1 px, got {args.max_hole}", "--max-hole")
    check_out_path(args.out, args.src)
    if args.out.exists() and not args.overwrite:
        raise InputError("already exists (use --overwrite)", str(args.out))
    estimator = DepthEstimator(args.estimate, args.device) if args.estimate else None
    reader = open_source(args, args.src)
    alignments: dict[str, dict[int, dict]] = {}
    episodes = _episodes(args, reader, estimator, alignments)
    n = write_dataset(episodes, args.out, args.format or reader.format_name, overwrite=args.overwrite)
    print(f"wrote {n} episodes to {args.out}")
    if estimator is not None:
        for ep_id, frames in alignments.items():
            res = [a["residual_m"] for a in frames.values()]
            print(f"{ep_id}: aligned {len(res)} frames on the robot, residual median {np.median(res) * 100:.2f} cm, "
                  f"worst {np.max(res) * 100:.2f} cm")
        if args.report is not None:
            args.report.write_text(json.dumps({k: {str(t): a for t, a in sorted(v.items())}
                                               for k, v in alignments.items()}, indent=1))
    return 0


def _episodes(args, reader, estimator, alignments) -> Iterator[Episode]:
    from r2rdreamer.robot.model import robot_model

    robot = None
    for k in range(len(reader)):
        ep = reader.episode(k)
        with input_context(f"{args.src}: episode {ep.episode_id}"):
            name = args.camera or next(iter(ep.cameras))
            if name not in ep.cameras:
                raise InputError(f"no camera {name!r} (have {sorted(ep.cameras)})", "--camera")
            cam = ep.cameras[name]
            w, h = cam.image_size
            if estimator is None:
                if cam.depth is None:
                    raise InputError("has no depth to fill (use --estimate)", f"cameras.{name}")
                depth = LoaderFrames(cam.num_frames, lambda t, d=cam.depth: fill_holes(d[t], args.max_hole)[0],
                                     (h, w), np.float32)
            else:
                if not cam.has_calibration:
                    raise InputError("estimated depth is aligned on the robot: the camera needs its calibration",
                                     f"cameras.{name}")
                robot = robot or robot_model(ep.robot.description)
                video = VideoInput.from_episode(ep, name, robot)
                per_frame = alignments.setdefault(ep.episode_id, {})
                depth = LoaderFrames(cam.num_frames, lambda t, v=video, r=per_frame: _estimated(v, t, estimator,
                                                                                              args.space, r),
                                     (h, w), np.float32)
            yield dataclasses.replace(ep, cameras={**ep.cameras, name: dataclasses.replace(cam, depth=depth)})
        print(f"depth for {ep.episode_id} done", file=sys.stderr)


def _estimated(video: VideoInput, t: int, estimator: DepthEstimator, space: str, record: dict) -> np.ndarray:
    relative = estimator(np.asarray(video.rgb[t]))
    with input_context(f"frame {t}"):
        fit = align_to_robot(relative, video.robot_depth(t), space)
    record[t] = {"scale": fit.scale, "shift": fit.shift, "residual_m": round(fit.residual_m, 5), "pixels": fit.pixels}
    return fit.apply(relative)
