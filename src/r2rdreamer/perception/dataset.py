"""Segment a whole dataset: every episode's task objects masked from prompts (or given masks) and
tracked through the episode, as a new stream of episodes with the masks in. Optionally scored
against the dataset's own masks (IoU) and written as overlay videos. Used by ``r2rdreamer
segment`` and by ``augment --prompts``."""

from __future__ import annotations

import dataclasses
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.framestore import FrameStore
from r2rdreamer.io import write_dataset
from r2rdreamer.perception import make_segmenter
from r2rdreamer.perception.prompts import PromptFile, load_prompts
from r2rdreamer.perception.quality import IoUReport
from r2rdreamer.perception.video import VideoInput
from r2rdreamer.utils.video import VideoWriter

PALETTE = np.array([[0, 0, 0], [230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48],
                    [145, 30, 180], [70, 240, 240], [240, 50, 230], [210, 245, 60]], np.uint8)


@dataclass(frozen=True)
class SegmentOptions:
    """Attributes:
        where: how errors name the source (its path).
        camera: the camera to segment (default: the prompts' camera, else the first).
        truth: score every episode against the dataset's own masks (``reports``).
        preview: a folder for one overlay video per episode; quiet: no progress lines.
    """

    where: str
    camera: str | None = None
    truth: bool = False
    preview: Path | None = None
    quiet: bool = True


def segment_dataset(src: Path, reader, prompts_path: Path, out: Path, backend: str = "flow",
                    quiet: bool = True) -> Path:
    """Write ``reader``'s episodes with masks from ``prompts_path`` to ``out`` (the ``augment
    --prompts`` step); an ``out`` already there is a finished one (written atomically) and kept."""
    if out.exists():
        return out
    prompts = load_prompts(prompts_path)
    options = SegmentOptions(str(src), quiet=quiet)
    scratch = out.parent / f".{out.name}.segment"
    write_dataset(segmented(options, reader, make_segmenter(backend), prompts, scratch, {}), out, reader.format_name)
    return out


def segmented(options: SegmentOptions, reader, segmenter, prompts: PromptFile | None, scratch: Path | None,
              reports: dict[str, IoUReport]) -> Iterator[Episode]:
    """``reader``'s episodes with the segmenter's masks on ``options.camera``, one at a time
    (frames in a store under ``scratch``, removed at the end); with ``options.truth`` each
    episode's IoU report lands in ``reports``."""
    from r2rdreamer.robot.model import robot_model

    robot = None
    try:
        for k in range(len(reader)):
            ep = reader.episode(k)
            with input_context(f"{options.where}: episode {ep.episode_id}"):
                camera = options.camera or (prompts.camera if prompts else None) or next(iter(ep.cameras))
                if robot is None and ep.cameras.get(camera) is not None and ep.cameras[camera].has_calibration:
                    robot = robot_model(ep.robot.description)
                video = VideoInput.from_episode(ep, camera, robot)
                if options.truth and video.truth is None:
                    raise InputError("--truth needs the source's own masks; this camera has none", f"cameras.{camera}")
                remap = None
                session = segmenter.start(video)
                if prompts is None:  # the given backend: the dataset names its objects
                    session.names.update(ep.object_names)
                for j, p in enumerate(prompts.for_episode(ep.episode_id) if prompts else []):
                    segmenter.add_prompt(session, p, f"{prompts.path}: prompt {j} ({p.name!r})")
                names = dict(session.names)
                if options.truth:
                    remap = truth_ids(ep.object_names, names)
                store = FrameStore([camera], video.num_frames, video.size, kinds=("masks",), root=scratch)
                report = IoUReport(names) if options.truth else None
                preview = OverlayPreview(options.preview / f"{ep.episode_id}.mp4", ep.fps) if options.preview else None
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
                    if not options.quiet:
                        print(f"segmented {ep.episode_id}: {len(names)} objects, {video.num_frames} frames",
                              file=sys.stderr)
                    cam = dataclasses.replace(ep.cameras[camera], masks=store.frames(camera, "masks"))
                    yield dataclasses.replace(ep, cameras={**ep.cameras, camera: cam}, object_names=names)
                finally:
                    store.close()
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def truth_ids(truth_names: dict[int, str], names: dict[int, str]) -> np.ndarray:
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


class OverlayPreview:
    """An overlay video: each object's mask blended in its colour, outlined."""

    def __init__(self, path: Path, fps: float) -> None:
        self.writer = VideoWriter(path, fps)

    def add(self, rgb: np.ndarray, labels: np.ndarray) -> None:
        color = PALETTE[labels % len(PALETTE)]
        on = labels > 0
        out = rgb.copy()
        out[on] = (0.5 * rgb[on] + 0.5 * color[on]).astype(np.uint8)
        edges = cv2.morphologyEx(labels.astype(np.uint16), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
        out[edges & on] = color[edges & on]
        self.writer.write(out)

    def close(self) -> None:
        self.writer.close()
