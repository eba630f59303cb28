"""``sam2``: Meta's SAM2 video predictor (the ``sam2`` package) from a local checkpoint.

The predictor is built from one of the package's configs (``sam2_hiera_t.yaml`` ... ``_l``)
and the checkpoint's weights; the device is CUDA when present. Prompts go in as SAM2 takes
them (pixel points with labels, a box, a mask); ``propagate`` runs SAM2's propagation forward
from the first prompt frame (and backward from it first, when that frame is not 0) and turns
its per-object mask logits into one label image per frame (overlaps go to the higher logit).

Two departures from SAM2's own ``init_state``, which loads every frame of the video into
memory as a normalised 1024x1024 tensor (12 MB a frame): frames are read from the episode
when SAM2 asks for them, and the per-frame memory outputs SAM2 no longer reads (older than its
memory window, not prompt frames) are dropped while propagating. Peak memory then no longer
grows with episode length.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.utils.device import pick_device
from r2rdreamer.core.frames import Frames
from r2rdreamer.perception.base import Segmenter, SegmentFrame, Session

IMG_MEAN = np.array([0.485, 0.456, 0.406], np.float32)  # SAM2's input normalisation
IMG_STD = np.array([0.229, 0.224, 0.225], np.float32)


def config_names() -> list[str]:
    """The model configs the installed ``sam2`` package ships."""
    import importlib.resources

    return sorted(p.name for p in importlib.resources.files("sam2_configs").iterdir() if p.name.endswith(".yaml"))


class _LazyFrames:
    """SAM2's ``images``: frame ``i`` resized to ``size x size``, normalised, on ``device``."""

    def __init__(self, rgb: Frames, size: int, device) -> None:
        self.rgb, self.size, self.device = rgb, size, device

    def __len__(self) -> int:
        return len(self.rgb)

    def __getitem__(self, i: int):
        import torch

        img = cv2.resize(np.asarray(self.rgb[int(i)]), (self.size, self.size), interpolation=cv2.INTER_LINEAR)
        x = (img.astype(np.float32) / 255.0 - IMG_MEAN) / IMG_STD
        return torch.from_numpy(x.transpose(2, 0, 1).copy()).to(self.device)


class Sam2Segmenter(Segmenter):
    """Args:
        checkpoint: the SAM2 checkpoint (``.pt``, e.g. ``sam2_hiera_tiny.pt``); None only with
            ``random_weights`` (tests: the masks are meaningless, every call path is real).
        config: a config of the ``sam2`` package (``config_names()``).
        device: ``auto`` (CUDA when present), ``cpu`` or ``cuda``.
        overrides: extra Hydra overrides of the model config.
    """

    name = "sam2"

    def __init__(self, checkpoint: Path | None = None, config: str = "sam2_hiera_t.yaml", device: str = "auto",
                 overrides: tuple[str, ...] = (), random_weights: bool = False) -> None:
        if checkpoint is None and not random_weights:
            raise InputError("the sam2 backend needs a checkpoint (download one of Meta's SAM2 checkpoints, e.g. "
                             "sam2_hiera_tiny.pt, and pass --sam2-checkpoint PATH)", "--sam2-checkpoint")
        if checkpoint is not None and not Path(checkpoint).is_file():
            raise InputError("SAM2 checkpoint not found", str(checkpoint))
        try:
            names = config_names()
        except ModuleNotFoundError:
            raise InputError("the sam2 package is not installed (pip install sam2==0.4.1)", "--backend sam2") from None
        if config not in names:
            raise InputError(f"unknown SAM2 config {config!r} (the installed package has {', '.join(names)})",
                             "--sam2-config")
        self.checkpoint, self.config, self.overrides = checkpoint, config, list(overrides)
        self.device = device
        self._predictor = None

    @property
    def predictor(self):
        if self._predictor is None:
            from sam2.build_sam import build_sam2_video_predictor

            device = pick_device(self.device)
            try:
                self._predictor = build_sam2_video_predictor(self.config, str(self.checkpoint) if self.checkpoint
                                                             else None, device=device,
                                                             hydra_overrides_extra=self.overrides)
            except (RuntimeError, KeyError) as err:  # state-dict mismatch: a checkpoint of another size
                raise InputError(f"cannot load it with config {self.config}: {str(err).splitlines()[0][:200]}",
                                 str(self.checkpoint)) from None
            import importlib.util

            if importlib.util.find_spec("sam2._C") is None:  # no compiled extension: its hole filling warns
                self._predictor.fill_hole_area = 0  # on every frame and is skipped anyway
        return self._predictor

    def propagate(self, session: Session) -> Iterator[SegmentFrame]:
        import torch

        anchor = session.first_prompt_frame
        with torch.inference_mode(), _autocast(self.predictor.device):
            state = self._init_state(session)
            for frame, prompts in sorted(session.prompts.items()):
                for p in prompts:
                    self._add(state, p)
            backward = []
            if anchor > 0:
                backward = [(t, cv2.imencode(".png", lab)[1], conf) for t, lab, conf in
                            self._run(state, session, anchor, reverse=True)]
            for t, png, conf in reversed(backward[1:]):
                yield SegmentFrame(t, cv2.imdecode(png, cv2.IMREAD_UNCHANGED), conf)
            for t, labels, conf in self._run(state, session, anchor, reverse=False):
                yield SegmentFrame(t, labels, conf)

    def _init_state(self, session: Session) -> dict:
        import sam2.sam2_video_predictor as module

        video = session.video
        w, h = video.size
        predictor = self.predictor
        frames = _LazyFrames(video.rgb, predictor.image_size, predictor.device)
        original = module.load_video_frames
        module.load_video_frames = lambda **_: (frames, h, w)
        try:
            return predictor.init_state(video_path=None)
        finally:
            module.load_video_frames = original

    def _add(self, state: dict, p) -> None:
        predictor = self.predictor
        if p.mask is not None:
            predictor.add_new_mask(state, p.frame, p.object_id, p.mask.astype(bool))
            return
        points = None if p.points is None else np.asarray(p.points, np.float32)
        labels = None if p.labels is None else np.asarray(p.labels, np.int32)
        box = None if p.box is None else np.asarray(p.box, np.float32)
        predictor.add_new_points_or_box(state, p.frame, p.object_id, points=points, labels=labels, box=box)

    def _run(self, state: dict, session: Session, start: int, reverse: bool):
        window = int(getattr(self.predictor, "num_maskmem", 7)) + 1
        for t, obj_ids, logits in self.predictor.propagate_in_video(state, start_frame_idx=start, reverse=reverse):
            scores = logits[:, 0].float().cpu().numpy()  # (N, H, W)
            best = scores.argmax(axis=0)
            on = scores.max(axis=0) > 0
            ids = np.asarray(obj_ids, np.uint16)
            labels = np.where(on, ids[best], 0).astype(np.uint16)
            conf = {int(i): float(1.0 / (1.0 + np.exp(-scores[k][labels == i].mean()))) if (labels == i).any()
                    else 0.0 for k, i in enumerate(obj_ids)}
            _forget(state, t + window if reverse else t - window)
            yield t, labels, conf


def _forget(state: dict, t: int) -> None:
    """Drop frame ``t``'s non-prompt outputs (past SAM2's memory window)."""
    state["output_dict"]["non_cond_frame_outputs"].pop(t, None)
    for per_obj in state["output_dict_per_obj"].values():
        per_obj["non_cond_frame_outputs"].pop(t, None)


def _autocast(device):
    import torch

    if getattr(device, "type", str(device)) == "cuda":
        return torch.autocast("cuda", dtype=torch.bfloat16)
    return contextlib.nullcontext()
