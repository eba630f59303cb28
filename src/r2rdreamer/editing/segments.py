"""Split a source trajectory into skill segments (the gripper interacts with an object) and
motion segments (free-space transfer between skills), the structure co-editing works on.

Automatic parsing: every change of the gripper command is an event (closing = grasp, opening =
release). The grasped object is the one whose lifted points lie nearest the end-effector at
the grasp or at the start of its approach (of several near ones, the one whose points then
follow the end-effector); the placement targets are the objects within ``place_radius`` of the
released object's points once it has come to rest, at the skill's last frame (none = the
table), ignoring objects riding on it. A skill spans the frames around its event while the end-effector
stays within ``approach_radius`` of where the event happened (approach, grasp, lift; or lower,
release, retreat); motion segments fill the gaps. A manual parse (frame ranges and objects)
can replace the automatic one. Frames are source frame indices, end exclusive; positions are
world-frame metres.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from r2rdreamer.core.actions import GRIPPER_CLOSED
from r2rdreamer.core.errors import InputError

GRASP, PLACE, MOTION = "grasp", "place", "motion"


@dataclass(frozen=True)
class ParseConfig:
    """Attributes:
        closed_above: gripper command in [0, 1] at or above which the gripper counts as closed.
        grasp_radius: the grasped object must have a point this close to the end-effector (m).
        place_radius: a placement target must have a point this close to the released object (m).
        approach_radius: a skill lasts while the end-effector is this close to its event pose (m).
    """

    closed_above: float = GRIPPER_CLOSED
    grasp_radius: float = 0.05
    place_radius: float = 0.04
    approach_radius: float = 0.08


@dataclass(frozen=True)
class Segment:
    """Frames ``[start, end)`` of the source trajectory.

    Attributes:
        kind: ``"grasp"``, ``"place"`` or ``"motion"``.
        event: the frame the gripper changes (skills), else None.
        object: the object grasped (grasp) or released (place), or None when none was near.
        targets: for a place, the objects the released object rests on (empty = the table).
        held: the object in the gripper at the segment's start (None = empty gripper).
        riders: objects resting on the grasped / released object (placed onto it earlier):
            they move with it while it is carried.
    """

    kind: str
    start: int
    end: int
    event: int | None = None
    object: int | None = None
    targets: tuple[int, ...] = ()
    held: int | None = None
    riders: tuple[int, ...] = ()

    @property
    def is_skill(self) -> bool:
        return self.kind != MOTION


def gripper_events(gripper: np.ndarray, closed_above: float = GRIPPER_CLOSED) -> list[tuple[int, str]]:
    """``[(frame, "grasp" | "place")]``: frames where the command crosses ``closed_above``."""
    closed = np.asarray(gripper, dtype=np.float64) >= closed_above
    changes = np.flatnonzero(closed[1:] != closed[:-1]) + 1
    return [(int(t), GRASP if closed[t] else PLACE) for t in changes]


def _distances(points: Mapping[int, np.ndarray], to: np.ndarray) -> dict[int, float]:
    """Object id -> smallest distance between its points and the points ``to (M, 3)``."""
    out = {}
    for k, p in points.items():
        if len(p):
            p = p[:: max(1, len(p) // 2000)]
            out[k] = float(np.sqrt(((p[:, None, :] - to[None, :, :]) ** 2).sum(axis=2).min()))
    return out


def _merge(*ds: dict[int, float]) -> dict[int, float]:
    out: dict[int, float] = {}
    for d in ds:
        for k, v in d.items():
            out[k] = min(v, out.get(k, np.inf))
    return out


def _moved_with_gripper(candidates: list[int], before: Mapping[int, np.ndarray], after: Mapping[int, np.ndarray],
                        ee_motion: np.ndarray) -> int | None:
    """Of several objects near the gripper, the one whose points followed the end-effector
    after the grasp (the object actually held), or None when none clearly did."""
    moved = {}
    for k in candidates:
        if len(before.get(k, ())) and len(after.get(k, ())):
            moved[k] = float(np.linalg.norm(after[k].mean(axis=0) - before[k].mean(axis=0)))
    if not moved:
        return None
    k = max(moved, key=moved.get)
    return k if moved[k] > 0.3 * float(np.linalg.norm(ee_motion)) else None


def _riders(carrier: int | None, supports: Mapping[int, tuple[int, ...]]) -> tuple[int, ...]:
    """Objects resting, directly or through others, on ``carrier`` (they move with it)."""
    if carrier is None:
        return ()
    out: set[int] = set()
    frontier = {carrier}
    while frontier:
        frontier = {k for k, on in supports.items() if set(on) & frontier and k not in out and k != carrier}
        out |= frontier
    return tuple(sorted(out))


def _skill_span(ee: np.ndarray, event: int, radius: float) -> tuple[int, int]:
    near = np.linalg.norm(ee - ee[event], axis=1) <= radius
    start, end = event, event + 1
    while start > 0 and near[start - 1]:
        start -= 1
    while end < len(ee) and near[end]:
        end += 1
    return start, end


def parse_segments(T_world_ee: np.ndarray, gripper: np.ndarray, object_points: Callable[[int], Mapping[int, np.ndarray]],
                   config: ParseConfig = ParseConfig()) -> list[Segment]:
    """Parse one demo.

    Args:
        T_world_ee: ``(T, 4, 4)`` end-effector poses.
        gripper: ``(T,)`` commands in [0, 1].
        object_points: frame -> {object id: world-frame points ``(N, 3)`` lifted at that frame}
            (called at event frames and skill boundaries only).
    """
    ee = np.asarray(T_world_ee, dtype=np.float64)[:, :3, 3]
    n = len(ee)
    skills: list[Segment] = []
    held: int | None = None
    supports: dict[int, tuple[int, ...]] = {}  # object -> what its last placement put it onto
    for t, kind in gripper_events(gripper, config.closed_above):
        start, end = _skill_span(ee, t, config.approach_radius)
        # the gripper hides part of the object at the event; the skill's first frame shows more
        at_event, before = object_points(t), object_points(start)
        if kind == GRASP:
            d = _merge(_distances(at_event, ee[t:t + 1]), _distances(before, ee[t:t + 1]))
            near = [k for k, v in d.items() if v <= config.grasp_radius]
            obj = _moved_with_gripper(near, at_event, object_points(end - 1), ee[end - 1] - ee[t]) \
                if len(near) > 1 else (near[0] if near else None)
            if obj is None and near:
                obj = min(near, key=d.get)
            riders = _riders(obj, supports)
            skills.append(Segment(GRASP, start, end, t, obj, (), None, riders))
            held = obj
        else:
            targets: tuple[int, ...] = ()
            riders = _riders(held, supports)
            # the released object has come to rest by the skill's last frame (the gripper is away)
            rest = object_points(end - 1)
            rest = rest if len(rest.get(held, ())) else at_event
            if held is not None and len(rest.get(held, ())):
                sample = rest[held][:: max(1, len(rest[held]) // 200)]
                others = {k: p for k, p in rest.items() if k != held and k not in riders}
                targets = tuple(sorted(k for k, v in _distances(others, sample).items() if v <= config.place_radius))
                supports[held] = targets
            skills.append(Segment(PLACE, start, end, t, held, targets, held, riders))
            held = None
    return _with_motions(_clip(skills), n)


def _clip(skills: list[Segment]) -> list[Segment]:
    """Split overlapping neighbouring skills halfway between their events."""
    out = list(skills)
    for i in range(1, len(out)):
        a, b = out[i - 1], out[i]
        if b.start < a.end:
            cut = (a.event + b.event + 1) // 2
            out[i - 1] = replace(a, end=max(a.event + 1, cut))
            out[i] = replace(b, start=min(b.event, max(cut, out[i - 1].end)))
    return out


def _with_motions(skills: list[Segment], n: int) -> list[Segment]:
    """Skills plus motion segments covering every other frame, in time order. A motion
    segment's ``held`` is the object carried through it."""
    out, t, held = [], 0, None
    for s in skills:
        if s.start > t:
            out.append(Segment(MOTION, t, s.start, held=held))
        out.append(s)
        t = s.end
        held = s.object if s.kind == GRASP else None
    if t < n:
        out.append(Segment(MOTION, t, n, held=held))
    return out


def held_per_frame(segments: tuple[Segment, ...], num_frames: int) -> tuple[list[int | None], list[tuple[int, ...]]]:
    """Per source frame: the object in the gripper (from the grasp to the release) and the
    objects riding on it."""
    held: list[int | None] = [None] * num_frames
    riders: list[tuple[int, ...]] = [()] * num_frames
    current: tuple[int, ...] = ()
    for s in segments:
        if s.kind == GRASP:
            current = s.riders
            span = range(s.event, s.end) if s.object is not None else range(0)
            obj = s.object
        elif s.kind == PLACE:
            current = s.riders
            span, obj = range(s.start, s.event), s.held
        else:
            span, obj = range(s.start, s.end), s.held
        if obj is not None:
            for t in span:
                held[t], riders[t] = obj, current
    return held, riders


@dataclass(frozen=True)
class SegmentEntry:
    """One skill of a manual parse (config ``editing.segments``): frames ``start..end-1``, the
    gripper event at ``event`` (default the middle), the ``object`` by name (a place's default:
    the object in hand), a place's ``targets`` (objects it puts the object onto; empty = the
    table)."""

    kind: Literal["grasp", "place"]
    start: int
    end: int
    event: int | None = None
    object: str | None = None
    targets: tuple[str, ...] = ()


def manual_segments(spec: Sequence[SegmentEntry], num_frames: int, object_ids: Mapping[str, int]) -> list[Segment]:
    """Skills given by a user (``SegmentEntry`` each, objects by name); motion segments are added."""
    skills, held = [], None
    for i, item in enumerate(spec):
        where = f"editing.segments[{i}]"
        kind, start, end = item.kind, item.start, item.end
        event = item.event if item.event is not None else (start + end) // 2
        if not 0 <= start <= event < end <= num_frames:
            raise InputError(f"needs 0 <= start <= event < end <= {num_frames}, got {start}, {event}, {end}", where)
        if skills and start < skills[-1].end:
            raise InputError(f"starts at {start}, before the previous skill ends ({skills[-1].end})", where)

        def lookup_one(name: str, field: str) -> int:
            if name not in object_ids:
                raise InputError(f"no object named {name!r} (have {sorted(object_ids)})", field)
            return object_ids[name]

        obj = None if item.object is None else lookup_one(item.object, f"{where}.object")
        if kind == GRASP:
            skills.append(Segment(GRASP, start, end, event, obj, (), None))
            held = obj
        else:
            targets = tuple(lookup_one(name, f"{where}.targets") for name in item.targets)
            skills.append(Segment(PLACE, start, end, event, obj if obj is not None else held, targets, held))
            held = None
    return _with_motions(skills, num_frames)


def format_table(segments: list[Segment], names: Mapping[int, str] | None = None) -> str:
    """The parse as a text table a user can check against the video."""
    names = names or {}

    def name(k: int | None, none: str = "-") -> str:
        return none if k is None else names.get(k, f"object {k}")

    rows = [("#", "kind", "frames", "event", "object", "onto", "in hand", "riding on it")]
    for i, s in enumerate(segments):
        rows.append((str(i), s.kind, f"{s.start}-{s.end - 1}", "-" if s.event is None else str(s.event),
                     name(s.object, "-" if not s.is_skill else "?"),
                     (", ".join(name(k) for k in s.targets) or "table") if s.kind == PLACE else "-",
                     name(s.held), ", ".join(name(k) for k in s.riders) or "-"))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows)
