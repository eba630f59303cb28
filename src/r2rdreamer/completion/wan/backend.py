"""``wan``: the learned completion backend behind the ``Completion`` interface.

Control frames stream in; the chunked sampler generates RGB one chunk at a time (the text
prompt is the task; each chunk after the first is conditioned on the previous chunk's last
frame; unknown environment pixels the fused static background knows are given to the model
as control pixels) and every generated frame is composed with its control frame as the paper does
(``compose``: control pixels kept, generated pixels in the unknown ones, feathered edge).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Iterable, Iterator
from pathlib import Path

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
    """

    name = "wan"

    def __init__(self, checkpoint: Path | CompletionModel, sampler: SamplerConfig = SamplerConfig(),
                 chunk: int | None = None, feather: int = 2, device: str = "auto", background: bool = True) -> None:
        self.device = pick_device(device, "completion.wan.device")
        self.cm = load(Path(checkpoint), self.device) if not isinstance(checkpoint, CompletionModel) else checkpoint
        self.cm.to(self.device).modules().eval()
        self.sampler, self.feather, self.background = sampler, feather, background
        self.chunk = chunk or self.cm.preset.frames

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
                yield rgb, unknown

        for generated in sampler(pairs()):
            rgb, unknown = pending.popleft()
            yield compose(rgb, unknown, generated, self.feather)
