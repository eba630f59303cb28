"""``wan``: the learned completion backend behind the ``Completion`` interface.

Control frames stream in; the chunked sampler generates RGB one chunk at a time (the text
prompt is the task; each chunk after the first is conditioned on the previous chunk's last
frame; unknown environment pixels the fused static background knows are given to the model
as control pixels) and every generated frame is composed with its control frame as the paper does
(``compose``: control pixels kept, generated pixels in the unknown ones, feathered edge).

The model runs at ``size``, by default the resolution its checkpoint was trained at, as a video
model trained at one resolution is run on videos of another: each control frame goes down to
``size`` (area average; a model pixel is a hole where any of its source pixels is one, so no
known colour mixes with a hole's black), each generated frame comes back up (bilinear), and
composition is at the output resolution, so every known pixel keeps its full-resolution value.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np
import torch

from r2rdreamer.completion.base import Completion, CompletionContext, background_fill, compose
from r2rdreamer.completion.wan.checkpoint import load
from r2rdreamer.completion.wan.model import CompletionModel
from r2rdreamer.completion.wan.sample import ChunkedSampler, SamplerConfig
from r2rdreamer.projection.render import ControlFrame
from r2rdreamer.utils.device import pick_device


class WanCompletion(Completion):
    """Args:
        checkpoint: a folder written by ``completion wan`` training (``checkpoint.save``), or a
            loaded ``CompletionModel``.
        sampler: steps, shift, colour matching, noise seed; chunk: frames per chunk (default:
            the preset's training clip length); feather: the composition's blend width (px).
        background: unknown environment pixels where the fused static background is known
            become control pixels before sampling (``completion.base.background_fill``), so the
            model generates only what nobody saw.
        size: ``(width, height)`` the model generates at (``model_frame``); None takes the
            size the checkpoint was trained at (``CompletionModel.trained_size``) or, for a
            checkpoint that does not record one, the control video's own.
    """

    name = "wan"

    def __init__(self, checkpoint: Path | CompletionModel, sampler: SamplerConfig = SamplerConfig(),
                 chunk: int | None = None, feather: int = 2, device: str = "auto", background: bool = True,
                 size: tuple[int, int] | None = None) -> None:
        self.device = pick_device(device, "completion.wan.device")
        self.cm = load(Path(checkpoint), self.device) if not isinstance(checkpoint, CompletionModel) else checkpoint
        self.cm.to(self.device).modules().eval()
        self.sampler, self.feather, self.background = sampler, feather, background
        self.chunk = chunk or self.cm.preset.frames
        self.size = size if size is not None else self.cm.trained_size

    def complete(self, frames: Iterable[ControlFrame], context: CompletionContext) -> Iterator[np.ndarray]:
        with torch.no_grad():
            text = self.cm.prompt([context.prompt])
        config = dataclasses.replace(self.sampler, seed=context.seed)
        sampler = ChunkedSampler(self.cm.model, self.cm.codec, text, self.chunk, config)
        pending: deque[tuple[np.ndarray, np.ndarray]] = deque()
        fill = self.background and context.background is not None

        def pairs():
            for frame in frames:
                rgb, unknown = background_fill(frame, context) if fill else (frame.rgb, frame.unknown)
                pending.append((rgb, unknown))
                yield model_frame(rgb, unknown, self.size)

        for generated in sampler(pairs()):
            rgb, unknown = pending.popleft()
            if generated.shape != rgb.shape:
                generated = cv2.resize(generated, (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_LINEAR)
            yield compose(rgb, unknown, generated, self.feather)


def model_frame(rgb: np.ndarray, unknown: np.ndarray, size: tuple[int, int] | None) -> tuple[np.ndarray, np.ndarray]:
    """A control frame ``uint8 (H, W, 3)`` and its holes ``bool (H, W)`` at ``size = (width,
    height)``: colours area-averaged, a pixel a hole where any pixel it covers is one. ``None``
    or the frame's own size returns them unchanged."""
    if size is None or (rgb.shape[1], rgb.shape[0]) == tuple(size):
        return rgb, unknown
    small = cv2.resize(rgb, tuple(size), interpolation=cv2.INTER_AREA)
    holes = cv2.resize(unknown.astype(np.float32), tuple(size), interpolation=cv2.INTER_AREA) > 0
    small[holes] = 0
    return small, holes
