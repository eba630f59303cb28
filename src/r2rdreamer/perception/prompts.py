"""Prompts as a person writes them (``prompts.yaml``), and a first frame to read coordinates off.

.. code-block:: yaml

    camera: front            # optional: default the dataset's first camera
    objects:                 # for every episode
      - name: pot
        points: [[412, 300], [430, 310]]   # pixel x, y on the object
        negative: [[380, 300]]             # optional: pixels not on it
      - name: onion
        box: [300, 280, 330, 305]          # x0, y0, x1, y1
        frame: 0                           # optional: the frame the prompt is on (default 0)
      - name: cloth
        mask: masks/cloth.png              # a label image; nonzero = the object (path relative to this file)
    episodes:                # optional: prompts for one episode instead of ``objects``
      episode_000003:
        - {name: pot, box: [400, 290, 460, 330]}

An object may have several prompts (on different frames): a later one re-anchors the
tracker there. Object ids follow the names' first appearance (1, 2, ...) unless ``id`` is given.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.io.metadata import load_structured_file
from r2rdreamer.perception.base import ObjectPrompt
from r2rdreamer.utils.images import read_image

Point = tuple[float, float]


@dataclass(frozen=True)
class PromptEntry:
    """One prompt as the file writes it (pixels of the prompt's frame)."""

    name: str | None = None
    id: int | None = None
    frame: int = 0
    points: tuple[Point, ...] = ()
    negative: tuple[Point, ...] = ()
    box: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1
    mask: str | None = None  # a label image, relative to the prompts file


@dataclass(frozen=True)
class PromptsFileEntry:
    """The file: ``objects`` for every episode, ``episodes`` for named ones."""

    camera: str | None = None
    objects: tuple[PromptEntry, ...] | None = None
    episodes: dict[str, tuple[PromptEntry, ...] | None] | None = None


@dataclass(frozen=True)
class PromptFile:
    """A parsed prompts file: ``objects`` for every episode, ``episodes`` for named ones."""

    path: Path
    camera: str | None
    objects: list[ObjectPrompt]
    episodes: dict[str, list[ObjectPrompt]]
    names: dict[int, str]

    def for_episode(self, episode_id: str) -> list[ObjectPrompt]:
        return self.episodes.get(episode_id, self.objects)


def load_prompts(path: Path) -> PromptFile:
    """Parse ``path`` (YAML or JSON); every problem raises ``InputError`` naming the entry."""
    path = Path(path)
    with input_context(path):
        entry = from_mapping(PromptsFileEntry, load_structured_file(path), "")
    ids: dict[str, int] = {}
    objects = [_prompt(e, path, f"{path}: objects[{k}]", ids) for k, e in enumerate(entry.objects or ())]
    episodes = {ep_id: [_prompt(e, path, f"{path}: episodes.{ep_id}[{k}]", ids) for k, e in enumerate(items or ())]
                for ep_id, items in (entry.episodes or {}).items()}
    if not objects and not episodes:
        raise InputError("no prompts: give 'objects' (and/or 'episodes')", str(path))
    return PromptFile(path, entry.camera, objects, episodes, {i: n for n, i in ids.items()})


def _prompt(entry: PromptEntry, path: Path, where: str, ids: dict[str, int]) -> ObjectPrompt:
    if entry.name is None:
        raise InputError("each prompt needs a 'name'", where)
    name = entry.name
    oid = entry.id if entry.id is not None else ids.get(name, max(ids.values(), default=0) + 1)
    if ids.get(name, oid) != oid or (name not in ids and oid in ids.values()):
        raise InputError(f"object id {oid} for {name!r} clashes with another object's", where)
    ids[name] = oid
    points = labels = None
    if entry.points or entry.negative:
        points = np.array(entry.points + entry.negative, np.float64).reshape(-1, 2)
        labels = np.array([1] * len(entry.points) + [0] * len(entry.negative), np.int64)
    mask = _mask(entry.mask, path, where) if entry.mask is not None else None
    return ObjectPrompt(oid, name, entry.frame, points, labels, entry.box, mask)


def _mask(value: Any, path: Path, where: str) -> np.ndarray:
    file = (path.parent / str(value)) if not Path(str(value)).is_absolute() else Path(str(value))
    image = read_image(file, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"mask image {file} cannot be read", where)
    return (image if image.ndim == 2 else image.max(axis=2)) > 0


def grid_image(rgb: np.ndarray, step: int | None = None) -> np.ndarray:
    """``uint8 (H', W', 3)``: ``rgb`` with a labelled pixel grid (every ``step`` px, labels on
    the top and left margins), enlarged so small frames stay readable, for reading prompt
    coordinates off without a GUI. Coordinates are the original frame's pixels."""
    h, w = rgb.shape[:2]
    scale = max(1, int(np.ceil(960 / max(w, h))))
    step = step or max(10, int(round(max(w, h) / 16 / 10)) * 10)
    big = cv2.resize(rgb, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    margin = 36
    out = np.full((h * scale + margin, w * scale + margin, 3), 255, np.uint8)
    out[margin:, margin:] = big
    for x in range(0, w, step):
        X = margin + x * scale
        out[margin:, X] = (out[margin:, X].astype(np.int16) // 2 + (0, 127, 127)).astype(np.uint8)
        cv2.putText(out, str(x), (X - 8, margin - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for y in range(0, h, step):
        Y = margin + y * scale
        out[Y, margin:] = (out[Y, margin:].astype(np.int16) // 2 + (0, 127, 127)).astype(np.uint8)
        cv2.putText(out, str(y), (2, Y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return out
