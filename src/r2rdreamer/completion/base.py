"""The completion interface: a masked control video in, realistic RGB frames out.

A backend receives the control frames of one augmented episode in time order (each with its
unknown-pixel mask: the holes ``Q`` plus pixels nothing hit) and yields one RGB frame per
control frame, streaming: it may hold a bounded window, never the episode. The final frame
is always composed as the paper does (``compose``): control pixels are kept where known,
generated pixels fill the unknown ones, with a feathered blend across the mask edge.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from r2rdreamer.projection.render import ENVIRONMENT, ControlFrame


@dataclass(frozen=True)
class CompletionContext:
    """What a backend may use besides the control frames.

    Attributes:
        prompt: the task's language instruction.
        reference: ``uint8 (H, W, 3)`` a real frame of the scene (the source's first frame), or None.
        background: ``uint8 (H, W, 3)`` the static background rendered in the target camera, and
        background_known: ``bool (H, W)`` where it is known (both None when not fused).
        seed: the episode's seed for a backend that draws noise.
    """

    prompt: str = ""
    reference: np.ndarray | None = None
    background: np.ndarray | None = None
    background_known: np.ndarray | None = None
    seed: int = 0


class Completion(ABC):
    """A completion backend (see the module docstring)."""

    name: str = ""

    @abstractmethod
    def complete(self, frames: Iterable[ControlFrame], context: CompletionContext) -> Iterator[np.ndarray]:
        """Yield one ``uint8 (H, W, 3)`` frame per control frame, in order."""


def background_fill(frame: ControlFrame, context: CompletionContext) -> tuple[np.ndarray, np.ndarray]:
    """The control frame with its unknown scene pixels (on the environment or on nothing)
    taken from the fused static background where it is known.

    Returns:
        ``uint8 (H, W, 3)`` the filled frame and ``bool (H, W)`` the pixels still unknown.
    """
    unknown = frame.unknown
    if context.background is None:
        return frame.rgb, unknown
    take = unknown & ((frame.label == ENVIRONMENT) | (frame.label == -1)) & context.background_known
    rgb = frame.rgb.copy()
    rgb[take] = context.background[take]
    return rgb, unknown & ~take


def feather_weights(unknown: np.ndarray, width: int) -> np.ndarray:
    """``float32 (H, W)`` weight of the generated image: 1 on unknown pixels, falling linearly
    to 0 over ``width`` pixels into the known region (0 = a hard edge)."""
    if width <= 0 or not unknown.any():
        return unknown.astype(np.float32)
    dist = cv2.distanceTransform((~unknown).astype(np.uint8), cv2.DIST_L2, 3)  # 0 on unknown pixels
    return np.clip(1.0 - dist / (width + 1.0), 0.0, 1.0).astype(np.float32)


def compose(control: np.ndarray, unknown: np.ndarray, generated: np.ndarray, feather: int = 2) -> np.ndarray:
    """Known control pixels, generated pixels in the unknown ones, blended over ``feather`` px."""
    w = feather_weights(unknown, feather)[..., None]
    out = control.astype(np.float32) * (1.0 - w) + generated.astype(np.float32) * w
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


class NoCompletion(Completion):
    """Leave unknown pixels black (ablations; inspecting the control video)."""

    name = "none"

    def complete(self, frames: Iterable[ControlFrame], context: CompletionContext) -> Iterator[np.ndarray]:
        for frame in frames:
            out = frame.rgb.copy()
            out[frame.unknown] = 0
            yield out
