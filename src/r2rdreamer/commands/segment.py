"""``r2rdreamer segment``: object masks for a dataset from a prompts file (or the first frame
with a pixel grid to write the prompts from)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.episode import Episode
from r2rdreamer.errors import InputError, input_context
from r2rdreamer.framestore import FrameStore
from r2rdreamer.io import FORMATS, write_dataset
from r2rdreamer.perception import BACKENDS, make_segmenter
from r2rdreamer.perception.prompts import PromptFile, grid_image, load_prompts
from r2rdreamer.perception.quality import IoUReport
from r2rdreamer.perception.video import VideoInput

PALETTE = np.array([[0, 0, 0], [230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48],
                    [145, 30, 180], [70, 240, 240], [240, 50, 230], [210, 245, 60]], np.uint8)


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
    episodes = _segmented(args, reader, segmenter, prompts, scratch, reports)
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


def segment_dataset(src: Path, reader, prompts_path: Path, out: Path, backend: str = "flow",
                    quiet: bool = True) -> Path:
    """Write ``reader``'s episodes with masks from ``prompts_path`` to ``out`` (the ``augment
    --prompts`` step); an ``out`` already there is a finished one (written atomically) and kept."""
    if out.exists():
        return out
    prompts = load_prompts(prompts_path)
    args = argparse.Namespace(src=src, camera=None, truth=False, preview=None, quiet=quiet)
    scratch = out.parent / f".{out.name}.segment"
    write_dataset(_segmented(args, reader, make_segmenter(backend), prompts, scratch, {}), out, reader.format_name)
    return out


def _segmented(args, reader, segmenter, prompts: PromptFile | None, scratch: Path,
               reports: dict[str, IoUReport]) -> Iterator[Episode]:
    from r2rdreamer.robot.model import robot_model

    robot = None
    try:
        for k in range(len(reader)):
            ep = reader.episode(k)
            with input_context(f"{args.src}: episode {ep.episode_id}"):
                camera = args.camera or (prompts.camera if prompts else None) or next(iter(ep.cameras))
                if robot is None and ep.cameras.get(camera) is not None and ep.cameras[camera].has_calibration:
                    robot = robot_model(ep.robot.description)
                video = VideoInput.from_episode(ep, camera, robot)
                if args.truth and video.truth is None:
                    raise InputError("--truth needs the source's own masks; this camera has none", f"cameras.{camera}")
                remap = None
                session = segmenter.start(video)
                if prompts is None:  # the given backend: the dataset names its objects
                    session.names.update(ep.object_names)
                for j, p in enumerate(prompts.for_episode(ep.episode_id) if prompts else []):
                    segmenter.add_prompt(session, p, f"{prompts.path}: prompt {j} ({p.name!r})")
                names = dict(session.names)
                if args.truth:
                    remap = _truth_ids(ep.object_names, names)
                store = FrameStore([camera], video.num_frames, video.size, kinds=("masks",), root=scratch)
                report = IoUReport(names) if args.truth else None
                preview = _Preview(args.preview / f"{ep.episode_id}.mp4", ep.fps) if args.preview else None
                try:
                    for frame in segmenter.propagate(session):
                        store.put(frame.t, camera, "masks", frame.labels)
                        if report is not None:
                            truth = np.asarray(video.truth[frame.t])
                            report.add(frame.labels, remap[truth[..., 0] if truth.ndim == 3 else truth])
                        if preview is not None:
                            preview.add(video.rgb[frame.t], frame.labels)
                    if preview is not None:
                        preview.close()
                    if report is not None:
                        reports[ep.episode_id] = report
                    if not args.quiet:
                        print(f"segmented {ep.episode_id}: {len(names)} objects, {video.num_frames} frames",
                              file=sys.stderr)
                    cam = dataclasses.replace(ep.cameras[camera], masks=store.frames(camera, "masks"))
                    yield dataclasses.replace(ep, cameras={**ep.cameras, camera: cam}, object_names=names)
                finally:
                    store.close()
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def _truth_ids(truth_names: dict[int, str], names: dict[int, str]) -> np.ndarray:
    """A lookup ``(65536,)`` from the dataset's mask ids to the prompts' ids, matched by name."""
    by_name = {n: i for i, n in truth_names.items()}
    missing = [n for n in names.values() if n not in by_name]
    if missing:
        raise InputError(f"--truth: the dataset has no object named {missing[0]!r} (it has "
                         f"{', '.join(sorted(by_name))})", "--prompts")
    remap = np.zeros(65536, np.uint16)
    for i, n in names.items():
        remap[by_name[n]] = i
    return remap


def _print_truth(reports: dict[str, IoUReport], path: Path | None) -> None:
    for ep_id, report in reports.items():
        print(f"\n{ep_id}: IoU against the dataset's masks")
        print("\n".join(report.lines()))
    overall = float(np.mean([r.mean() for r in reports.values()])) if reports else float("nan")
    print(f"\nmean IoU over {len(reports)} episodes: {overall:.3f}")
    if path is not None:
        data = {"mean": round(overall, 4), "episodes": {k: r.to_dict() for k, r in reports.items()}}
        path.write_text(json.dumps(data, indent=1))


class _Preview:
    """An overlay video: each object's mask blended in its colour, outlined."""

    def __init__(self, path: Path, fps: float) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.tmp, self.fps, self.writer = path, path.with_name(f".{path.name}.partial.mp4"), fps, None

    def add(self, rgb: np.ndarray, labels: np.ndarray) -> None:
        color = PALETTE[labels % len(PALETTE)]
        on = labels > 0
        out = rgb.copy()
        out[on] = (0.5 * rgb[on] + 0.5 * color[on]).astype(np.uint8)
        edges = cv2.morphologyEx(labels.astype(np.uint16), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
        out[edges & on] = color[edges & on]
        if self.writer is None:
            h, w = out.shape[:2]
            self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(self.fps), (w, h))
        self.writer.write(cv2.cvtColor(out, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.tmp.replace(self.path)


def _first_frame(args, reader) -> int:
    if not 0 <= args.episode < len(reader):
        raise InputError(f"the dataset has episodes 0..{len(reader) - 1}", "--episode")
    ep = reader.episode(args.episode)
    camera = args.camera or next(iter(ep.cameras))
    if camera not in ep.cameras:
        raise InputError(f"no camera {camera!r} (have {sorted(ep.cameras)})", "--camera")
    image = grid_image(np.asarray(ep.cameras[camera].rgb[0]))
    args.first_frame.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.first_frame), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise InputError("cannot write the image (use a .png path)", str(args.first_frame))
    w, h = ep.cameras[camera].image_size
    print(f"wrote {args.first_frame}: {ep.episode_id} camera {camera}, frame 0 ({w}x{h} px, grid in pixels)")
    return 0
