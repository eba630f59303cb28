"""Self-supervised training pairs (paper sec. 3.3): a clean clip is the target, the same clip
with synthetic holes black-filled is the control.

Two kinds of holes, each temporally coherent over the clip:

- ``projection``: augment - occlude - augment back. Each object's lifted points ``P_t`` are
  moved by one rigid transform ``T`` per clip (about the object's centre; translation and yaw
  ranges below), CamVis decides under the current camera which moved points stay trusted,
  and the trusted points are mapped back: ``Q_self = S(Pi(P_t)) minus S(Pi(P_t[trusted]))``
  in the original image. The external ring (the object's polygon dilated,
  ``external_occlusion_ring``) is added.
- ``drop``: a sampled share of each object's pixels, the part beyond a random direction's
  quantile (the same direction and share for the whole clip).

Pairs are written as ``PAIRS/pairs/<index>.npz`` (``target uint8 (F, h, w, 3)``, ``holes bool
(F, h, w)``, ``prompt``, ``kind``) plus ``PAIRS/index.json``, so training streams them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.io.metadata import load_structured_file
from r2rdreamer.projection.occlusion import backside_proxy, camvis, external_occlusion_ring, self_occlusion_holes
from r2rdreamer.projection.render import ProjectionConfig
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.utils.video import write_video


@dataclass(frozen=True)
class PairConfig:
    """Attributes:
        frames: clip length (``1 + 4k``); size: ``(width, height)`` of the written pairs.
        projection_share: share of ``projection`` pairs (the rest are ``drop``).
        shift, yaw: the per-clip object transform's translation (m, x and y) and yaw (rad) ranges.
        drop: range of the share of object pixels a ``drop`` pair removes.
    """

    frames: int = 17
    size: tuple[int, int] = (64, 48)
    projection_share: float = 0.5
    shift: float = 0.08
    yaw: float = 0.6
    drop: tuple[float, float] = (0.2, 0.8)


def _rigid(rng: np.random.Generator, centre: np.ndarray, shift: float, yaw: float) -> np.ndarray:
    """A world-frame transform: yaw about the vertical through ``centre``, then a shift in x, y."""
    a = rng.uniform(-yaw, yaw)
    c, s = np.cos(a), np.sin(a)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = centre - R @ centre + np.r_[rng.uniform(-shift, shift, 2), 0.0]
    return T


def projection_holes(scene: SourceScene, t: int, transforms: dict[int, np.ndarray],
                     config: ProjectionConfig = ProjectionConfig()) -> np.ndarray:
    """``bool (H, W)``: the projection-consistent holes of source frame ``t`` for per-object
    transforms ``{object id: T (4, 4)}`` (augment, occlude, augment back)."""
    w, h = scene.camera.image_size
    K, T_wc = scene.K, scene.T_world_cam(t)
    T_cw = invert(T_wc)
    labels = scene.camera.mask(t)
    holes = np.zeros((h, w), bool)
    for k, obj in scene.objects(t).items():
        if k not in transforms or len(obj) < 4:
            continue
        T = transforms[k]
        proxy = backside_proxy(obj.points, T_wc[:3, 3], config.delta, config.camvis_radius, float(K[0, 0]))
        trusted = camvis(transform_points(T_cw @ T, obj.points), transform_points(T_cw @ T, proxy), K, (w, h),
                         config.camvis_radius, config.hpr_gamma)
        holes |= self_occlusion_holes(transform_points(T_cw, obj.points), trusted, K, (w, h), splat_radius=0)
        holes |= external_occlusion_ring(labels == k, config.ext_scale)
    return holes


def drop_holes(labels: np.ndarray, plan: dict[int, tuple[np.ndarray, float]]) -> np.ndarray:
    """``bool (H, W)``: for each object ``k`` with ``(direction (2,), share)``, its pixels beyond
    the ``1 - share`` quantile along the direction."""
    holes = np.zeros(labels.shape, bool)
    for k, (direction, share) in plan.items():
        v, u = np.nonzero(labels == k)
        if not len(u):
            continue
        along = u * direction[0] + v * direction[1]
        cut = np.quantile(along, 1.0 - share)
        holes[v[along >= cut], u[along >= cut]] = True
    return holes


def _resize(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    return cv2.resize(frame, tuple(size), interpolation=cv2.INTER_AREA)


def make_pair(scene: SourceScene, start: int, kind: str, rng: np.random.Generator, config: PairConfig) -> dict:
    """One pair from the clip of ``scene`` starting at ``start``."""
    ids = sorted(int(k) for k in scene.episode.object_names)
    if kind == "projection":
        objects0 = scene.objects(start)
        transforms = {k: _rigid(rng, objects0[k].points.mean(axis=0), config.shift, config.yaw)
                      for k in ids if k in objects0 and len(objects0[k])}
    else:
        plan = {}
        for k in ids:
            a = rng.uniform(0, 2 * np.pi)
            plan[k] = (np.array([np.cos(a), np.sin(a)]), rng.uniform(*config.drop))
    targets, holes = [], []
    for t in range(start, start + config.frames):
        q = projection_holes(scene, t, transforms) if kind == "projection" else drop_holes(scene.camera.mask(t), plan)
        targets.append(_resize(np.asarray(scene.camera.rgb[t]), config.size))
        holes.append(_resize(q.astype(np.float32), config.size) > 0)  # a low-res pixel with any hole is a hole
    return {"target": np.stack(targets), "holes": np.stack(holes), "prompt": scene.episode.task, "kind": kind}


def write_pairs(scenes: list[SourceScene], out: Path, num: int, seed: int = 0, config: PairConfig = PairConfig(),
                previews: int = 3) -> dict:
    """Write ``num`` pairs drawn from ``scenes`` (pair ``i`` from ``(seed, i)``: its episode,
    clip, kind and transforms) to ``out``; returns the index."""
    out = Path(out)
    (out / "pairs").mkdir(parents=True, exist_ok=True)
    entries = []
    for i in range(num):
        rng = np.random.default_rng([seed, i])
        scene = scenes[int(rng.integers(len(scenes)))]
        if scene.num_frames < config.frames:
            raise ValueError(f"episode {scene.episode.episode_id} has {scene.num_frames} frames, a clip needs "
                             f"{config.frames}")
        start = int(rng.integers(scene.num_frames - config.frames + 1))
        kind = "projection" if rng.random() < config.projection_share else "drop"
        pair = make_pair(scene, start, kind, rng, config)
        name = f"{i:06d}.npz"
        tmp = out / "pairs" / f".{name}.partial.npz"
        np.savez_compressed(tmp, target=pair["target"], holes=pair["holes"], prompt=pair["prompt"], kind=kind)
        tmp.replace(out / "pairs" / name)
        entries.append({"file": f"pairs/{name}", "episode": scene.episode.episode_id, "start": start, "kind": kind,
                        "hole_share": float(pair["holes"].mean())})
        if i < previews:
            _preview(out / "previews" / f"{i:06d}.mp4", pair, scene.episode.fps)
    index = {"frames": config.frames, "size": list(config.size), "seed": seed, "pairs": entries}
    (out / "index.json").write_text(json.dumps(index, indent=1))
    return index


def _preview(path: Path, pair: dict, fps: float) -> None:
    """target | control (black-filled) side by side."""
    def rows():
        for frame, q in zip(pair["target"], pair["holes"]):
            control = frame.copy()
            control[q] = 0
            yield np.concatenate([frame, control], axis=1)

    write_video(path, rows(), fps)


def read_index(root: Path) -> list[dict]:
    """``PAIRS/index.json``'s entries, each naming a pair file that exists (``InputError``
    naming the file and entry otherwise)."""
    root = Path(root)
    path = root / "index.json"
    if not path.is_file():
        raise InputError("no index.json: not a pair folder (make one with `r2rdreamer completion pairs`)", str(root))
    pairs = load_structured_file(path).get("pairs")
    if not isinstance(pairs, list) or not pairs:
        raise InputError("must be a non-empty list of pairs", f"{path}: pairs")
    for k, entry in enumerate(pairs):
        if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
            raise InputError("must be an object with a 'file' string", f"{path}: pairs[{k}]")
        if not (root / entry["file"]).is_file():
            raise InputError(f"{entry['file']} is missing", f"{path}: pairs[{k}].file")
    return pairs


def load_pair(root: Path, entry: dict) -> dict:
    with np.load(Path(root) / entry["file"]) as data:
        return {"target": data["target"], "holes": data["holes"], "prompt": str(data["prompt"]), "kind": str(data["kind"])}
