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

from r2rdreamer.core.errors import InputError
from r2rdreamer.io.metadata import load_structured_file
from r2rdreamer.perception.base import ObjectPrompt

KEYS = {"name", "id", "frame", "points", "negative", "box", "mask"}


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
    data = load_structured_file(path)
    unknown = set(data) - {"camera", "objects", "episodes"}
    if unknown:
        raise InputError(f"unknown key {sorted(unknown)[0]!r} (camera, objects, episodes)", str(path))
    ids: dict[str, int] = {}
    objects = _entries(data.get("objects") or [], path, "objects", ids)
    episodes = {}
    raw_eps = data.get("episodes") or {}
    if not isinstance(raw_eps, dict):
        raise InputError("must map episode ids to lists of prompts", f"{path}: episodes")
    for ep_id, entries in raw_eps.items():
        episodes[str(ep_id)] = _entries(entries or [], path, f"episodes.{ep_id}", ids)
    if not objects and not episodes:
        raise InputError("no prompts: give 'objects' (and/or 'episodes')", str(path))
    camera = data.get("camera")
    return PromptFile(path, None if camera is None else str(camera), objects, episodes,
                      {i: n for n, i in ids.items()})


def _entries(entries: Any, path: Path, field: str, ids: dict[str, int]) -> list[ObjectPrompt]:
    if not isinstance(entries, list):
        raise InputError("must be a list of prompts", f"{path}: {field}")
    return [_prompt(e, path, f"{path}: {field}[{k}]", ids) for k, e in enumerate(entries)]


def _prompt(entry: Any, path: Path, where: str, ids: dict[str, int]) -> ObjectPrompt:
    if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
        raise InputError("each prompt needs a 'name'", where)
    unknown = set(entry) - KEYS
    if unknown:
        raise InputError(f"unknown key {sorted(unknown)[0]!r} ({', '.join(sorted(KEYS))})", where)
    name = entry["name"]
    oid = int(entry["id"]) if "id" in entry else ids.get(name, max(ids.values(), default=0) + 1)
    if ids.get(name, oid) != oid or (name not in ids and oid in ids.values()):
        raise InputError(f"object id {oid} for {name!r} clashes with another object's", where)
    ids[name] = oid
    try:
        points, labels = _points(entry)
        box = tuple(float(v) for v in entry["box"]) if "box" in entry else None
        frame = int(entry.get("frame", 0))
    except (TypeError, ValueError):
        raise InputError("points are [[x, y], ...], box is [x0, y0, x1, y1], frame an integer", where) from None
    if box is not None and len(box) != 4:
        raise InputError("box must be [x0, y0, x1, y1]", where)
    mask = _mask(entry["mask"], path, where) if "mask" in entry else None
    return ObjectPrompt(oid, name, frame, points, labels, box, mask)


def _points(entry: dict) -> tuple[np.ndarray | None, np.ndarray | None]:
    pos = [list(map(float, p)) for p in entry.get("points") or []]
    neg = [list(map(float, p)) for p in entry.get("negative") or []]
    if not pos and not neg:
        return None, None
    points = np.array(pos + neg, np.float64).reshape(-1, 2)
    return points, np.array([1] * len(pos) + [0] * len(neg), np.int64)


def _mask(value: Any, path: Path, where: str) -> np.ndarray:
    file = (path.parent / str(value)) if not Path(str(value)).is_absolute() else Path(str(value))
    image = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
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
