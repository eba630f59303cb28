"""Sample co-edits of one source demo and keep the feasible ones (``Planner.plan``).

One candidate draws a rigid transform per transform group (``binding.bind``), a robot start
configuration and a camera. The static scene (the first frame and after every release) is
tested inside the sampler, so a crowded table costs draws, not candidates: an object leaves
its placement region (``out_of_region``), two objects break their order rule
(``out_of_order``), footprints overlap (``overlap``), an object leaves the table
(``off_table``) or the view (``out_of_view``). A candidate is then tested along its
assembled trajectory: IK fails at some frame (``unreachable``), a joint moves more than the
bound between frames (``joint_jump``; a regenerated motion is first slowed down by the excess
and solved again), the arm or the object it carries comes within the margin of another object
(``collision``; a regenerated motion segment is first re-planned with the next transit
height). A test only rejects what the source itself passes, so an object the source shows
half outside the image is not held to the in-view rule. Every rejection carries a detail
(which objects, joint, segment) that ``editing.diagnose`` turns into advice.

Randomness: candidate ``a`` of plan ``(seed, source_index, augment_index)`` draws from
``default_rng([seed, source_index, augment_index])`` in a fixed order (its placement draws
included), and its IK restarts from ``default_rng([seed, source_index, augment_index, a])``;
a plan depends on nothing else.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.editing.binding import bind, rigid_transform
from r2rdreamer.editing.collision import CollisionTest
from r2rdreamer.editing.config import EditConfig, PlacementRegion, TransformRange
from r2rdreamer.editing.diagnose import REASONS, Rejection, SegmentLabels
from r2rdreamer.editing.feasibility import fraction_in_view, off_table, overlapping_pairs, resting_pairs
from r2rdreamer.editing.kinematics import MAX_STRETCH, TrajectoryIK, half_turn
from r2rdreamer.editing.plan import EditPlan
from r2rdreamer.editing.segments import PLACE, held_per_frame
from r2rdreamer.editing.source import EditSource
from r2rdreamer.editing.trajectory import Trajectory, assemble, carries, object_transforms, with_gaps
from r2rdreamer.editing.variation import perturb_camera, start_configuration
from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.geometry.camera import TargetCamera
from r2rdreamer.robot.model import RobotModel

__all__ = ["REASONS", "Candidate", "Group", "PlanFailure", "Planner", "Rejection"]


@dataclass(frozen=True)
class Group:
    """A transform group: its members' variables, the range it is sampled in, its pivot and
    (when its first object has one) the world-frame region its pivot lands in."""

    root: str
    members: tuple[str, ...]
    range: TransformRange
    pivot: np.ndarray
    region: PlacementRegion | None = None

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the ``(x, y, z, roll, pitch, yaw)`` offset."""
        lo, hi = self.range.low.copy(), self.range.high.copy()
        if self.region is not None:
            lo[:2] = np.array([self.region.x[0], self.region.y[0]]) - self.pivot[:2]
            hi[:2] = np.array([self.region.x[1], self.region.y[1]]) - self.pivot[:2]
            if self.region.yaw is not None:
                lo[5], hi[5] = self.region.yaw
        return lo, hi


@dataclass(frozen=True)
class Candidate:
    offsets: dict[str, np.ndarray]  # group root -> (6,)
    q_start: np.ndarray
    camera: TargetCamera


@dataclass(frozen=True)
class PlanFailure:
    """No candidate passed within the attempt budget."""

    source_index: int
    augment_index: int
    attempts: int
    rejections: dict[str, int]
    details: dict[str, int] = field(default_factory=dict)


class Planner:
    """Plans co-edits of ``source`` for the arm ``robot`` under ``config``."""

    def __init__(self, source: EditSource, robot: RobotModel, config: EditConfig = EditConfig()) -> None:
        self.source, self.robot, self.config = source, robot, config
        self.segs = with_gaps(source.segments)
        self.table = config.sampling.table if config.sampling.table is not None else source.table
        self.ids = tuple(sorted(source.pivots))
        self._check_regions()
        self.held, self.riders = held_per_frame(source.segments, source.num_frames)
        self.configs = [0] + [s.end - 1 for s in self.segs if s.kind == PLACE]
        self.labels = SegmentLabels(self.segs, source.name)
        identity = {k: np.eye(4) for k in self.ids}
        self._source_state = {f: self._static_state(f, identity, source.camera) for f in self.configs}
        # objects resting on one another at the start (a cloth draped over its rack) move as one;
        # objects that merely stand close (a pot beside its stove) do not
        resting = resting_pairs(source.points[0], config.sampling.footprint_cell)
        self.binding = bind(self.segs, list(self.ids), together=sorted(resting & self._source_state[0][0]))
        self.groups = [self._group(root, members) for root, members in self.binding.groups.items()]
        self.carries = carries(self.segs)
        self.ik = TrajectoryIK(robot, source.fps, config.motion, self.labels)
        self.max_joint_step = self.ik.max_step
        self.collisions = CollisionTest(source, robot, self.ids, self.configs, config.motion)

    # ------------------------------------------------------------------ setup
    def _check_regions(self) -> None:
        names = {self.source.name(k) for k in self.ids}
        for name in self.config.sampling.regions:
            if name not in names:
                raise InputError(f"no object named {name!r} (have {sorted(names)})", f"editing.sampling.regions.{name}")
        for i, rule in enumerate(self.config.sampling.order):
            for key in ("first", "second"):
                if getattr(rule, key) not in names:
                    raise InputError(f"no object named {getattr(rule, key)!r} (have {sorted(names)})",
                                     f"editing.sampling.order[{i}].{key}")

    def _group(self, root: str, members: tuple[str, ...]) -> Group:
        sampling, src = self.config.sampling, self.source
        objs = [int(v.split(":")[1]) for v in members if v.startswith("obj:")]
        if objs:
            rng = sampling.range_of(src.name(objs[0]))
            for k in objs[1:]:
                rng = rng.intersect(sampling.range_of(src.name(k)))
            return Group(root, members, rng, src.pivots[objs[0]], sampling.regions.get(src.name(objs[0])))
        seg = self.segs[int(members[0].split(":")[1])]
        k = self.binding.placed.get(members[0])
        pts = src.points.get(seg.end - 1, {}).get(k) if k is not None else None
        pivot = pts.mean(axis=0) if pts is not None and len(pts) else src.states[seg.event][:3, 3]
        return Group(root, members, sampling.table_place, pivot)

    # --------------------------------------------------------------- sampling
    def _draw_once(self, rng: np.random.Generator) -> Candidate:
        offsets = {}
        for g in self.groups:
            lo, hi = g.bounds()
            offsets[g.root] = rng.uniform(lo, hi)
        var = self.config.variation
        dq = rng.uniform(*var.robot_start, size=len(self.robot.joint_names))
        az, el = rng.uniform(*var.camera_rotation, size=2)
        move = rng.uniform(*var.camera_translation, size=3)
        q0 = start_configuration(self.source.joints[0], dq, self.robot.q_low, self.robot.q_high)
        camera = perturb_camera(self.source.camera, float(az), float(el), move, self.source.table_z)
        return Candidate(offsets, q0, camera)

    def draw(self, rng: np.random.Generator, rejections: Counter | None = None,
             details: Counter | None = None) -> Candidate | Rejection:
        """A candidate whose static scene passes (drawn up to ``sampling.placement_tries``
        times; each failed draw is counted in ``rejections`` / ``details``), else the last
        draw's rejection."""
        last: Rejection | None = None
        for _ in range(self.config.sampling.placement_tries):
            c = self._draw_once(rng)
            last = self.static_rejection(c)
            if last is None:
                return c
            if rejections is not None:
                rejections[last.reason] += 1
            if details is not None:
                details[last.key] += 1
        assert last is not None
        return last

    def transforms(self, c: Candidate) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
        """(skill position -> transform, object id -> initial transform) of a candidate."""
        T = {g.root: rigid_transform(c.offsets[g.root], g.pivot) for g in self.groups}
        skills = {j: (np.eye(4) if g is None else T[g]) for j, g in self.binding.skill_group.items()}
        return skills, {k: T[self.binding.object_group[k]] for k in self.ids}

    # ------------------------------------------------------------------ tests
    def _static_state(self, f: int, X: dict[int, np.ndarray], camera: TargetCamera):
        """At source frame ``f``: overlapping pairs, objects off the table, per-object view share."""
        pts = {k: transform_points(X[k], p) for k, p in self.source.points[f].items()
               if k in X and self.held[f] != k and k not in self.riders[f]}
        s = self.config.sampling
        pairs = overlapping_pairs(pts, s.footprint_cell, s.clearance)
        off = {k for k, p in pts.items() if off_table(p, self.table, s.clearance)}
        view = {k: fraction_in_view(p, camera) for k, p in pts.items()}
        return pairs, off, view

    def static_configurations(self, skills: dict[int, np.ndarray],
                              initial: dict[int, np.ndarray]) -> dict[int, dict[int, np.ndarray]]:
        """Source frame of each static configuration -> object id -> its transform there: the
        initial one, or that of the last placement that put it (or what it rides on) down
        (``skills`` and ``initial`` as ``transforms`` gives them)."""
        X = dict(initial)
        out = {0: dict(X)}
        for j, s in enumerate(self.segs):
            if s.kind == PLACE:
                for k in ((s.object,) if s.object is not None else ()) + tuple(s.riders):
                    if k in X:
                        X[k] = skills[j]
                out[s.end - 1] = dict(X)
        return out

    def static_rejection(self, c: Candidate) -> Rejection | None:
        """The first static test ``c`` fails (see the module), or None."""
        s = self.config.sampling
        skills, initial = self.transforms(c)
        centres = {self.source.name(k): transform_points(initial[k], self.source.pivots[k][None])[0] for k in self.ids}
        for name, centre in centres.items():
            region = s.regions.get(name)
            if region is not None and not region.contains(centre):
                return Rejection("out_of_region", name)
        for rule in s.order:
            if not rule.holds(centres[rule.first], centres[rule.second]):
                return Rejection("out_of_order", f"{rule.first} not below {rule.second} in world {rule.axis}")
        for f, X in self.static_configurations(skills, initial).items():
            pairs, off, view = self._static_state(f, X, c.camera)
            src_pairs, src_off, src_view = self._source_state[f]
            when = "" if f == 0 else f" after {self.labels.ending_at(f)}"
            if pairs - src_pairs:
                a, b = sorted(pairs - src_pairs)[0]
                return Rejection("overlap", f"{self.source.name(a)} and {self.source.name(b)}{when}")
            if off - src_off:
                return Rejection("off_table", f"{self.source.name(min(off - src_off))}{when}")
            for k, v in view.items():
                if v < s.min_in_view <= src_view.get(k, 0.0):
                    return Rejection("out_of_view", f"{self.source.name(k)}{when}")
        return None

    def turns(self, skills: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
        """Skill position -> the gripper's turn ``F`` (identity or a half turn about
        ``motion.grip_symmetry``), one per carry: whichever reaches the carry's event poses with
        the joints nearest the source's (``TrajectoryIK.closer_turn``)."""
        axis = self.config.motion.grip_symmetry
        if axis is None:
            return {}
        members: dict[int, list[int]] = {}
        for j, s in enumerate(self.segs):
            if s.is_skill and self.carries[j] is not None:
                members.setdefault(self.carries[j], []).append(j)
        flip, out = half_turn(np.asarray(axis, dtype=np.float64)), {}
        for js in members.values():
            events = [self.segs[j].event if self.segs[j].event is not None else self.segs[j].start for j in js]
            targets = [skills[j] @ self.source.states[e] for j, e in zip(js, events)]
            F = self.ik.closer_turn(targets, self.source.joints[events], flip)
            out.update({j: F for j in js})
        return out

    # ------------------------------------------------------------------- plan
    def check(self, c: Candidate, rng: np.random.Generator):
        """``(trajectory, joints, object transforms)`` of a candidate whose static scene passed,
        else its ``Rejection``."""
        skills, initial = self.transforms(c)
        turns = self.turns(skills)
        start_pose = self.robot.T_base_ee(c.q_start)
        m = self.config.motion
        lifts = {row: m.lifts[0] for row, s in enumerate(self.segs) if not s.is_skill}
        stretch: dict[int, float] = {}
        rounds = 0
        for _ in range(len(m.lifts) + m.retime_rounds):
            traj = assemble(self.source, skills, start_pose, lifts, m, turns, stretch)
            q = self.ik.solve(traj, c.q_start, rng)
            if isinstance(q, Rejection):
                return q
            jumps = self.ik.jumps(traj, q)
            if jumps is not None:
                slower, rejection = jumps
                if not slower or rounds >= m.retime_rounds:
                    return rejection
                stretch = {**stretch, **{k: stretch.get(k, 1.0) * f for k, f in slower.items()}}
                if max(stretch.values()) > MAX_STRETCH:
                    return rejection
                rounds += 1
                continue
            X = object_transforms(self.source, traj, initial, self.ids)
            hit = self.collisions.colliding_segments(traj, self.segs, q, X)
            if not hit:
                return traj, q, X
            label = self.labels.of(min(hit))
            if any(self.segs[k].is_skill for k in hit):
                return Rejection("collision", f"in {label}")
            for k in hit:
                level = m.lifts.index(lifts[k]) + 1 if lifts[k] in m.lifts else len(m.lifts)
                if level >= len(m.lifts):
                    return Rejection("collision", f"in {label} at every transit height")
                lifts[k] = m.lifts[level]
        return Rejection("collision", "no transit height and timing passed")

    def plan(self, seed: int, source_index: int, augment_index: int) -> EditPlan | PlanFailure:
        """The first feasible candidate of plan ``(seed, source_index, augment_index)``."""
        rng = np.random.default_rng([seed, source_index, augment_index])
        rejections: Counter[str] = Counter()
        details: Counter[str] = Counter()
        for attempt in range(self.config.sampling.attempts):
            c = self.draw(rng, rejections, details)
            if isinstance(c, Rejection):
                continue  # counted by the sampler
            result = self.check(c, np.random.default_rng([seed, source_index, augment_index, attempt]))
            if isinstance(result, Rejection):
                rejections[result.reason] += 1
                details[result.key] += 1
                continue
            traj, q, X = result
            return self._plan(seed, source_index, augment_index, attempt + 1, rejections, details, c, traj, q, X)
        return PlanFailure(source_index, augment_index, self.config.sampling.attempts, dict(rejections), dict(details))

    def _plan(self, seed, source_index, augment_index, attempts, rejections, details, c: Candidate,
              traj: Trajectory, q: np.ndarray, X: np.ndarray) -> EditPlan:
        src = self.source
        _, initial = self.transforms(c)
        objects = {}
        for j, s in enumerate(self.segs):
            if s.is_skill:
                objects[j] = {"object": None if s.object is None else src.name(s.object),
                              "onto": [src.name(k) for k in s.targets], "group": self.binding.skill_group.get(j)}
        return EditPlan(src.episode_id, seed, source_index, augment_index, attempts, dict(rejections), self.ids,
                        tuple(src.name(k) for k in self.ids), {g: tuple(map(float, v)) for g, v in c.offsets.items()},
                        initial, c.q_start, c.camera, traj.segments, objects, traj.source_frames, traj.states,
                        traj.commands, traj.gripper_state, traj.gripper_action, q, X, details=dict(details))
