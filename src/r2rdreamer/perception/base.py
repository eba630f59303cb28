"""Object segmentation and tracking through an episode's camera stream.

A ``Segmenter`` works on a ``Session``: start one on a ``VideoInput`` (one camera of an
episode), add ``ObjectPrompt``s (points, a box or a mask of one object on one frame), then
``propagate`` yields one ``SegmentFrame`` per video frame, in order: a label image with the
prompts' stable object ids and a per-object confidence. Prompts on a frame after the first
are propagated backward to frame 0 as well as forward.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.perception.video import VideoInput


@dataclass(frozen=True)
class ObjectPrompt:
    """What a person says about one object on one frame.

    Attributes:
        object_id: the label the object gets (1..65535), stable over the video.
        name: the object's name (``object_names`` of the written dataset).
        frame: the frame the prompt is on.
        points: ``float (N, 2)`` pixel ``(x, y)``; labels: ``int (N,)`` 1 = on the object,
            0 = not on it (both None if no points).
        box: ``(x0, y0, x1, y1)`` pixels, or None.
        mask: ``bool (H, W)``, or None.
    """

    object_id: int
    name: str
    frame: int = 0
    points: np.ndarray | None = None
    labels: np.ndarray | None = None
    box: tuple[float, float, float, float] | None = None
    mask: np.ndarray | None = None

    def check(self, num_frames: int, size: tuple[int, int], where: str = "prompt") -> None:
        """Raise ``InputError`` naming ``where`` unless the prompt fits a ``size = (W, H)`` video."""
        w, h = size
        if not 1 <= self.object_id <= 65535:
            raise InputError(f"object id must be in 1..65535, got {self.object_id}", where)
        if not 0 <= self.frame < num_frames:
            raise InputError(f"frame {self.frame} outside the video's 0..{num_frames - 1}", where)
        if self.points is None and self.box is None and self.mask is None:
            raise InputError("give points, a box or a mask", where)
        if self.points is not None:
            p = np.asarray(self.points)
            if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
                raise InputError(f"points must be a list of [x, y], got shape {p.shape}", where)
            if (p[:, 0] < 0).any() or (p[:, 0] >= w).any() or (p[:, 1] < 0).any() or (p[:, 1] >= h).any():
                raise InputError(f"a point lies outside the {w}x{h} image", where)
            if self.labels is None or len(self.labels) != len(p) or not set(np.unique(self.labels)) <= {0, 1}:
                raise InputError("labels must give 1 (on the object) or 0 (not on it) for every point", where)
            if not (np.asarray(self.labels) == 1).any():
                raise InputError("at least one point must be on the object (label 1)", where)
        if self.box is not None:
            x0, y0, x1, y1 = self.box
            if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
                raise InputError(f"box {list(self.box)} is not [x0, y0, x1, y1] inside the {w}x{h} image", where)
        if self.mask is not None:
            if self.mask.shape != (h, w):
                raise InputError(f"mask shape {self.mask.shape} is not the image's {(h, w)}", where)
            if not self.mask.any():
                raise InputError("mask is empty", where)


@dataclass(frozen=True)
class SegmentFrame:
    """Attributes:
        t: the frame index.
        labels: ``uint16 (H, W)`` object ids, 0 = none.
        confidence: object id -> [0, 1] (how well the tracked model explains this frame;
            backend specific, 1 on a prompt frame).
    """

    t: int
    labels: np.ndarray
    confidence: dict[int, float]


@dataclass
class Session:
    """A segmentation session: the video, the prompts given so far (by frame), and the
    backend's own state (``state``, owned by the backend)."""

    video: VideoInput
    prompts: dict[int, list[ObjectPrompt]] = field(default_factory=dict)
    names: dict[int, str] = field(default_factory=dict)
    state: object | None = None

    @property
    def first_prompt_frame(self) -> int:
        if not self.prompts:
            raise InputError("no prompts: add at least one object prompt before propagating")
        return min(self.prompts)


class Segmenter(ABC):
    """A segmentation backend (see the module docstring)."""

    name: str = ""

    def start(self, video: VideoInput) -> Session:
        """A new session on ``video``."""
        return Session(video)

    def add_prompt(self, session: Session, prompt: ObjectPrompt, where: str = "prompt") -> None:
        """Add ``prompt`` to ``session`` (checked against the video; ``where`` names it in errors)."""
        prompt.check(session.video.num_frames, session.video.size, where)
        known = session.names.get(prompt.object_id)
        if known is not None and known != prompt.name:
            raise InputError(f"object id {prompt.object_id} is already {known!r}, not {prompt.name!r}", where)
        if any(p.object_id == prompt.object_id for p in session.prompts.get(prompt.frame, [])):
            raise InputError(f"object {prompt.name!r} has two prompts on frame {prompt.frame}", where)
        session.names[prompt.object_id] = prompt.name
        session.prompts.setdefault(prompt.frame, []).append(prompt)

    @abstractmethod
    def propagate(self, session: Session) -> Iterator[SegmentFrame]:
        """Yield one ``SegmentFrame`` per frame of the video, frames 0..T-1 in order."""
