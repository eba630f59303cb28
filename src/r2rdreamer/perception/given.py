"""``given``: the masks already in the dataset (the simulator writes them), used as they are."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.perception.base import ObjectPrompt, Segmenter, SegmentFrame, Session


class GivenSegmenter(Segmenter):
    """Reads the camera's own masks; prompts are optional (they only name the objects)."""

    name = "given"

    def add_prompt(self, session: Session, prompt: ObjectPrompt, where: str = "prompt") -> None:
        session.names[prompt.object_id] = prompt.name

    def propagate(self, session: Session) -> Iterator[SegmentFrame]:
        truth = session.video.truth
        if truth is None:
            raise InputError("the dataset has no masks to use: segment it with --backend flow or sam2 and a "
                             "prompts file", "--backend given")
        for t in range(session.video.num_frames):
            labels = np.asarray(truth[t])
            labels = (labels[..., 0] if labels.ndim == 3 else labels).astype(np.uint16)
            yield SegmentFrame(t, labels, {i: 1.0 for i in session.names})
