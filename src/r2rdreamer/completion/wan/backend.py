"""``wan``: the learned completion backend behind the ``Completion`` interface.

Control frames stream in; the chunked sampler generates RGB one chunk at a time (the text
prompt is the task; each chunk after the first is conditioned on the previous chunk's last
frame) and every generated frame is composed with its control frame as the paper does
(``compose``: control pixels kept, generated pixels in the unknown ones, feathered edge).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
import torch

from r2rdreamer.completion.base import Completion, CompletionContext, compose
from r2rdreamer.completion.wan.checkpoint import CompletionModel, load
from r2rdreamer.completion.wan.sample import ChunkedSampler, SamplerConfig
from r2rdreamer.projection.render import ControlFrame


def pick_device(device: str = "auto") -> str:
    """``auto``: CUDA when present, else CPU."""
    return ("cuda" if torch.cuda.is_available() else "cpu") if device == "auto" else device


class WanCompletion(Completion):
    """Args:
        checkpoint: a folder written by ``completion wan`` training (``checkpoint.save``), or a
            loaded ``CompletionModel``.
        sampler: steps, shift, colour matching, noise seed; chunk: frames per chunk (default:
            the preset's training clip length); feather: the composition's blend width (px).
    """

    name = "wan"

    def __init__(self, checkpoint: Path | CompletionModel, sampler: SamplerConfig = SamplerConfig(),
                 chunk: int | None = None, feather: int = 2, device: str = "auto") -> None:
        self.cm = load(Path(checkpoint)) if not isinstance(checkpoint, CompletionModel) else checkpoint
        self.device = pick_device(device)
        self.cm.to(self.device).modules().eval()
        self.sampler, self.feather = sampler, feather
        self.chunk = chunk or self.cm.preset.frames

    def complete(self, frames: Iterable[ControlFrame], context: CompletionContext) -> Iterator[np.ndarray]:
        with torch.no_grad():
            text = self.cm.prompt([context.prompt])
        config = dataclasses.replace(self.sampler, seed=context.seed)
        sampler = ChunkedSampler(self.cm.model, self.cm.codec, text, self.chunk, config)
        pending: deque[ControlFrame] = deque()

        def pairs():
            for frame in frames:
                pending.append(frame)
                yield frame.rgb, frame.unknown

        for generated in sampler(pairs()):
            frame = pending.popleft()
            yield compose(frame.rgb, frame.unknown, generated, self.feather)
