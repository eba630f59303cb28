"""``classical``: a weight-free CPU completion backend.

Per frame, in order, for the unknown pixels:

1. pixels on the environment or on nothing take the static background rendered in the target
   camera, where it is known (the fused background: what the source saw behind the arm and
   the moved objects);
2. what is still missing there takes the last colour the control video showed at that pixel
   within ``max_age`` frames (temporal propagation; the target camera is static);
3. everything left (an object's never-seen side, unseen arm surfaces) is inpainted from its
   surroundings (``cv2.inpaint``, Telea);

then the result is composed with the control frame (``compose``: feathered at the mask edge).
Only the last-seen image of one frame is kept, so memory does not grow with episode length.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import cv2
import numpy as np

from r2rdreamer.completion.base import Completion, CompletionContext, background_fill, compose
from r2rdreamer.projection.render import ENVIRONMENT, ControlFrame


class ClassicalCompletion(Completion):
    """Args:
        feather: blend width at the mask edge (px).
        inpaint_radius: neighbourhood of ``cv2.inpaint`` (px).
        max_age: frames a last-seen colour stays usable.
    """

    name = "classical"

    def __init__(self, feather: int = 2, inpaint_radius: int = 3, max_age: int = 30) -> None:
        self.feather, self.inpaint_radius, self.max_age = feather, inpaint_radius, max_age

    def complete(self, frames: Iterable[ControlFrame], context: CompletionContext) -> Iterator[np.ndarray]:
        last = age = None
        for frame in frames:
            unknown = frame.unknown
            if last is None:
                last = np.zeros_like(frame.rgb)
                age = np.full(unknown.shape, np.iinfo(np.int32).max // 2, np.int32)
            gen, todo = background_fill(frame, context)
            gen = gen.copy() if gen is frame.rgb else gen
            scene = todo & ((frame.label == ENVIRONMENT) | (frame.label == -1))
            take = scene & (age <= self.max_age)
            gen[take] = last[take]
            todo &= ~take
            if todo.any():
                gen = cv2.inpaint(gen, todo.astype(np.uint8), self.inpaint_radius, cv2.INPAINT_TELEA)
            seen = ~unknown
            last[seen] = frame.rgb[seen]
            age += 1
            age[seen] = 0
            yield compose(frame.rgb, unknown, gen, self.feather)
