"""``flow``: a weight-free tracker for CPU users (dense optical flow + depth + the arm's model).

Each object is a rigid 3D template lifted from its prompt mask (``rigid.py``). From frame to
frame, candidate motions are scored against the new depth and colour (``Visibility.score``):

- ``static``; ``ee``: the end effector's motion (the object is in the gripper: favoured when
  the object is at the closed gripper, where the fingers hide most of it);
- ``flow``: a robust rigid fit (RANSAC) to the template's visible pixels moved by OpenCV's
  DIS optical flow and lifted with the new depth;
- ``with j``: another object's chosen motion (an object carried inside another).

The best one poses the template; its visible points, splatted and checked against the
measured depth, are the object's mask. The arm's pixels (its URDF rendered at the recorded
joints) are never an object's, so the gripper occluding an object hides it without losing
it, and the object is found again where the model says it is once the gripper moves away.
Region growing (``grow.py``) adds what the template has not seen; an object whose template
no longer fits (``fit`` below ``deformable_fit``: a cloth) also takes the flow-warped previous
mask, and its template is re-lifted from what it shows now. Without depth or calibration the
tracker warps masks with the flow and grows them by colour (2D only; weaker).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from r2rdreamer.core.actions import gripper_closed
from r2rdreamer.geometry.camera import transform_points, unproject
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.perception.base import Segmenter, SegmentFrame, Session
from r2rdreamer.perception.grow import Background, grow
from r2rdreamer.perception.initial import prompt_mask
from r2rdreamer.perception.rigid import DEPTH_TOL_M, Visibility, lift_pixels, ransac_rigid, visibility
from r2rdreamer.perception.video import VideoInput

STATIC_BONUS = 0.02  # ties go to "not moving"
MOMENTUM_BONUS = 0.05  # and then to the motion chosen last frame
ATTACH_BONUS = 0.1  # an object at the closed gripper moves with it unless the frame says otherwise
ATTACH_M = 0.04  # "at the gripper": a template point this close to the end effector


@dataclass
class _Track:
    """One object's template (object frame = world at its prompt) and state."""

    points: np.ndarray
    colors: np.ndarray
    palette: np.ndarray  # colours at the prompt (region growing)
    T_world_obj: np.ndarray = field(default_factory=lambda: np.eye(4))
    last: str = "static"
    fit: float = 1.0
    attached: bool = False  # at the closed gripper (see ATTACH_M)


class FlowSegmenter(Segmenter):
    """Args:
        grow_steps: pixel rings region growing may add per frame.
        deformable_fit: below this template fit an object is treated as deforming.
        seed: the RANSAC draws.
    """

    name = "flow"

    def __init__(self, grow_steps: int = 3, deformable_fit: float = 0.6, seed: int = 0) -> None:
        self.grow_steps, self.deformable_fit, self.seed = grow_steps, deformable_fit, seed

    def propagate(self, session: Session) -> Iterator[SegmentFrame]:
        video, anchor = session.video, session.first_prompt_frame
        backward = []
        if anchor > 0:  # frames before the first prompt: tracked backward, yielded first
            backward = [_encode(f) for f in self._pass(session, range(anchor, -1, -1))][1:]
        for item in reversed(backward):
            yield _decode(item)
        yield from self._pass(session, range(anchor, video.num_frames))

    def _pass(self, session: Session, order: range) -> Iterator[SegmentFrame]:
        video = session.video
        dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        rng = np.random.default_rng(self.seed)
        tracks: dict[int, _Track] = {}
        labels = background = None
        prev = None
        for t in order:
            rgb = video.rgb[t]
            depth = video.depth[t] if video.depth is not None else None
            robot = video.robot_pixels(t, depth)
            body = robot if not _closed(video, t) else video.robot_pixels(t, depth, fingers=False)
            if prev is None:
                labels, conf = np.zeros(rgb.shape[:2], np.uint16), {}
            else:
                labels, conf = self._step(video, prev, t, tracks, labels, rgb, depth, (robot, body), background, dis,
                                          rng)
            for p in session.prompts.get(t, []):  # (re-)anchor the prompted objects here
                mask = prompt_mask(p, rgb, depth, f"prompt for {p.name!r} on frame {t}", K=video.K, exclude=robot)
                labels[labels == p.object_id] = 0
                labels[mask] = p.object_id
                tracks[p.object_id] = self._template(video, t, mask & ~robot, rgb, depth)
                conf[p.object_id] = 1.0
            if background is None and depth is not None:
                background = Background.at(depth, rgb, labels > 0, robot)
            prev = (t, rgb, depth, (robot, body))
            yield SegmentFrame(t, labels.copy(), conf)

    @staticmethod
    def _template(video: VideoInput, t: int, mask: np.ndarray, rgb: np.ndarray, depth: np.ndarray | None) -> _Track:
        if not video.has_geometry:
            colors = rgb[mask].astype(np.float64)
            return _Track(np.zeros((0, 3)), colors, colors)
        points, uv = lift_pixels(mask, depth, video.K, video.T_world_cam[t])
        colors = rgb[uv[:, 1].astype(int), uv[:, 0].astype(int)].astype(np.float64)
        return _Track(points, colors, colors)

    def _step(self, video, prev, t, tracks, labels, rgb, depth, arm, background, dis, rng):
        """Frame ``t`` from frame ``prev``'s tracks. ``arm``: the arm's pixels with and without
        the fingers; a held object is checked against the arm without them (a closed command's
        model closes the fingers over it)."""
        t0, rgb0, depth0, (robot0, body0) = prev
        robot, body = arm
        g0, g1 = cv2.cvtColor(rgb0, cv2.COLOR_RGB2GRAY), cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        back = dis.calc(g1, g0, None)  # t -> t0
        h, w = labels.shape
        gy, gx = np.mgrid[0:h, 0:w].astype(np.float32)
        warped = cv2.remap(labels, gx + back[..., 0], gy + back[..., 1], cv2.INTER_NEAREST, borderValue=0)
        if not video.has_geometry:
            return self._step_2d(tracks, warped, rgb, robot)
        forward = dis.calc(g0, g1, None)  # t0 -> t
        K, T_prev, T_now = video.K, video.T_world_cam[t0], video.T_world_cam[t]
        ee0, ee1 = video.T_world_ee(t0), video.T_world_ee(t)
        closed = _closed(video, t)
        for tr in tracks.values():
            tr.attached = bool(closed and ee0 is not None and len(tr.points) and np.linalg.norm(
                transform_points(tr.T_world_obj, tr.points) - ee0[:3, 3], axis=1).min() < ATTACH_M)
        prev_arm = {i: body0 if tr.attached else robot0 for i, tr in tracks.items()}
        now_arm = {i: body if tr.attached else robot for i, tr in tracks.items()}
        cands = {i: self._candidates(tr, K, T_prev, T_now, (depth0, rgb0, prev_arm[i]), depth, now_arm[i], forward,
                                     ee0, ee1, rng) for i, tr in tracks.items()}
        first = {i: _choose(tr, cands[i], K, T_now, (depth, rgb, now_arm[i]))[0] for i, tr in tracks.items()}
        masks, zbufs = {}, {}
        for i, tr in tracks.items():
            options = dict(cands[i])
            options.update({f"with {j}": cands[j][first[j]] for j in tracks if j != i and first[j] != "static"})
            name, vis = _choose(tr, options, K, T_now, (depth, rgb, now_arm[i]))
            tr.T_world_obj = options[name] @ tr.T_world_obj
            tr.last, tr.fit = name.split(" ")[0], vis.fit
            masks[i], zbufs[i] = _mask(vis, depth, now_arm[i])
            if tr.fit < self.deformable_fit:
                extra = (warped == i) & ~robot & (depth > 0)
                masks[i] |= extra
                zbufs[i] = np.where(extra & ~np.isfinite(zbufs[i]), depth, zbufs[i])
        out = _composite(masks, zbufs, (h, w))
        fg = background.foreground(depth, rgb)
        out[(out > 0) & ~fg] = 0
        before = out.copy()
        # an object in the gripper grows over known background only: the table it leaves (its
        # footprint, no known background) touches it at lift-off, and a point taken there would
        # ride with its template from then on
        held = frozenset(i for i, tr in tracks.items() if tr.attached)
        grow(out, {i: tr.palette for i, tr in tracks.items()}, depth, rgb, ~robot & (depth > 0) & fg,
             background.known, self.grow_steps, known_only=held)
        for i, tr in tracks.items():
            self._update_template(tr, i, out, before, depth, rgb, K, T_now)
        return out, {i: round(tr.fit, 4) for i, tr in tracks.items()}

    def _update_template(self, tr: _Track, i: int, labels, before, depth, rgb, K, T_world_cam) -> None:
        deforming = tr.fit < self.deformable_fit and (labels == i).sum() > 10
        new = (labels == i) if deforming else (labels == i) & (before != i)
        if not new.any():
            return
        points, uv = lift_pixels(new, depth, K, T_world_cam)
        points = transform_points(invert(tr.T_world_obj), points)
        colors = rgb[uv[:, 1].astype(int), uv[:, 0].astype(int)].astype(np.float64)
        if deforming:  # the template is what the object shows now
            tr.points, tr.colors = points, colors
            return
        tr.points, tr.colors = _dedupe(np.concatenate([tr.points, points]), np.concatenate([tr.colors, colors]))

    @staticmethod
    def _candidates(tr, K, T_prev, T_now, frame_prev, depth, robot, forward, ee0, ee1, rng) -> dict[str, np.ndarray]:
        cands = {"static": np.eye(4)}
        if ee0 is not None:
            cands["ee"] = ee1 @ invert(ee0)
        vis = visibility(tr.points, tr.colors, tr.T_world_obj, K, T_prev, *frame_prev)
        seen = vis.match
        if seen.sum() < 6:
            return cands
        h, w = depth.shape
        u0, v0 = vis.ui[seen], vis.vi[seen]
        u1, v1 = u0 + forward[v0, u0, 0], v0 + forward[v0, u0, 1]
        ui, vi = np.round(u1).astype(np.int64), np.round(v1).astype(np.int64)
        ok = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        ok[ok] &= (depth[vi[ok], ui[ok]] > 0) & ~robot[vi[ok], ui[ok]]
        if ok.sum() < 6:
            return cands
        a = transform_points(tr.T_world_obj, tr.points[seen][ok])
        b = transform_points(T_now, unproject(K, np.stack([u1[ok], v1[ok]], 1), depth[vi[ok], ui[ok]]))
        fitted = ransac_rigid(a, b, rng)
        if fitted is not None:
            cands["flow"] = fitted
        return cands

    def _step_2d(self, tracks, warped, rgb, robot):
        out = np.where(robot, 0, warped).astype(np.uint16)
        conf = {}
        for i in tracks:
            before = max(int((warped == i).sum()), 1)
            conf[i] = round(float((out == i).sum()) / before, 4)
        grow(out, {i: tr.palette for i, tr in tracks.items()}, np.zeros(out.shape, np.float32), rgb, ~robot,
             np.ones(out.shape, bool), self.grow_steps)
        return out, conf


def _closed(video: VideoInput, t: int) -> bool:
    """The gripper command at frame ``t`` holds (``core.actions.gripper_closed``)."""
    return video.gripper is not None and bool(gripper_closed(video.gripper[t]))


def _choose(tr: _Track, options: dict[str, np.ndarray], K, T_world_cam, frame) -> tuple[str, Visibility]:
    best = None
    for name, delta in options.items():
        vis = visibility(tr.points, tr.colors, delta @ tr.T_world_obj, K, T_world_cam, *frame)
        score = vis.score + (STATIC_BONUS if name == "static" else 0.0) + \
            (MOMENTUM_BONUS if name.split(" ")[0] == tr.last else 0.0) + \
            (ATTACH_BONUS if name == "ee" and tr.attached else 0.0)
        if best is None or score > best[0]:
            best = (score, name, vis)
    return best[1], best[2]


def _mask(vis: Visibility, depth: np.ndarray, robot: np.ndarray, tol: float = DEPTH_TOL_M
          ) -> tuple[np.ndarray, np.ndarray]:
    """The posed template's pixels: its z-buffer (min-filtered over 3x3 to close splat gaps)
    where the measured depth agrees, off the arm. Returns the mask and the z-buffer (inf = none)."""
    zbuf = np.full(depth.shape, np.inf, np.float32)
    ok = vis.inside
    np.minimum.at(zbuf, (vis.vi[ok], vis.ui[ok]), vis.z[ok].astype(np.float32))
    zbuf = cv2.erode(zbuf, np.ones((3, 3), np.uint8))
    return np.isfinite(zbuf) & (np.abs(depth - zbuf) < tol) & ~robot, zbuf


def _composite(masks: dict[int, np.ndarray], zbufs: dict[int, np.ndarray], shape) -> np.ndarray:
    """One label image: where masks overlap, the nearer object wins."""
    out = np.zeros(shape, np.uint16)
    near = np.full(shape, np.inf, np.float32)
    for i, m in masks.items():
        take = m & (zbufs[i] < near)
        out[take], near[take] = i, zbufs[i][take]
    return out


def _dedupe(points: np.ndarray, colors: np.ndarray, voxel: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
    """Keep one point per ``voxel``-metre cell, the oldest first."""
    _, first = np.unique(np.floor(points / voxel).astype(np.int64), axis=0, return_index=True)
    first.sort()
    return points[first], colors[first]


def _encode(frame: SegmentFrame) -> tuple[int, bytes, dict[int, float]]:
    return frame.t, cv2.imencode(".png", frame.labels)[1].tobytes(), frame.confidence


def _decode(item: tuple[int, bytes, dict[int, float]]) -> SegmentFrame:
    t, png, conf = item
    return SegmentFrame(t, cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED), conf)
