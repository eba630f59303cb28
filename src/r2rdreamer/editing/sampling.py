"""Sample co-edits of one source demo and keep the feasible ones (``Planner.plan``).

One candidate draws a rigid transform per transform group (``binding.bind``), a robot start
configuration and a camera. It is then checked, cheapest test first, at the static scene
configurations (the first frame and after every release): footprints overlap (``overlap``),
an object leaves the table (``off_table``) or the view (``out_of_view``); then along the
assembled trajectory: IK fails at some frame (``unreachable``), a joint moves more than the
bound between frames (``joint_jump``), the arm or the object it carries comes within the
margin of another object (``collision``; a regenerated motion segment is first re-planned
with the next transit height). A test only rejects what the source itself passes, so an
object the source shows half outside the image is not held to the in-view rule.

Randomness: candidate ``a`` of plan ``(seed, source_index, augment_index)`` draws from
``default_rng([seed, source_index, augment_index])`` in a fixed order, and its IK restarts
from ``default_rng([seed, source_index, augment_index, a])``; a plan depends on nothing else.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from r2rdreamer.editing.binding import bind, rigid_transform
from r2rdreamer.editing.config import FALLBACK_JOINT_STEP, EditConfig, TransformRange
from r2rdreamer.editing.feasibility import fraction_in_view, off_table, overlapping_pairs
from r2rdreamer.editing.collision import CollisionTest
from r2rdreamer.editing.plan import EditPlan
from r2rdreamer.editing.segments import PLACE, held_per_frame
from r2rdreamer.editing.source import EditSource
from r2rdreamer.editing.trajectory import Trajectory, assemble, object_transforms, with_gaps
from r2rdreamer.editing.variation import perturb_camera, start_configuration
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.projection.video import TargetCamera
from r2rdreamer.robot.model import RobotModel

REASONS = ("overlap", "off_table", "out_of_view", "unreachable", "joint_jump", "collision")


@dataclass(frozen=True)
class Group:
    """A transform group: its members' variables, the range it is sampled in and its pivot."""

    root: str
    members: tuple[str, ...]
    range: TransformRange
    pivot: np.ndarray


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


def joint_step_bound(robot: RobotModel, fps: float, step: float | None) -> np.ndarray:
    """``(J,)`` largest change per frame of each joint (rad): ``step``, or the URDF velocity
    limit over ``fps``."""
    if step is not None:
        return np.full(len(robot.joint_names), float(step))
    v = np.asarray(robot.model.velocityLimit[robot.v_index], dtype=np.float64)
    return np.where(np.isfinite(v) & (v > 0), v / fps, FALLBACK_JOINT_STEP)


class Planner:
    """Plans co-edits of ``source`` for the arm ``robot`` under ``config``."""

    def __init__(self, source: EditSource, robot: RobotModel, config: EditConfig = EditConfig()) -> None:
        self.source, self.robot, self.config = source, robot, config
        self.segs = with_gaps(source.segments)
        self.table = config.sampling.table if config.sampling.table is not None else source.table
        self.ids = tuple(sorted(source.pivots))
        self.held, self.riders = held_per_frame(source.segments, source.num_frames)
        self.configs = [0] + [s.end - 1 for s in self.segs if s.kind == PLACE]
        identity = {k: np.eye(4) for k in self.ids}
        self._source_state = {f: self._static_state(f, identity, source.camera) for f in self.configs}
        # objects resting on one another at the start (a cloth draped over its rack) move as one
        self.binding = bind(self.segs, list(self.ids), together=sorted(self._source_state[0][0]))
        self.groups = [self._group(root, members) for root, members in self.binding.groups.items()]
        self.max_joint_step = joint_step_bound(robot, source.fps, config.motion.max_joint_step)
        self.collisions = CollisionTest(source, robot, self.ids, self.configs, config.motion)

    # ------------------------------------------------------------------ setup
    def _group(self, root: str, members: tuple[str, ...]) -> Group:
        sampling, src = self.config.sampling, self.source
        objs = [int(v.split(":")[1]) for v in members if v.startswith("obj:")]
        if objs:
            rng = sampling.range_of(src.name(objs[0]))
            for k in objs[1:]:
                rng = rng.intersect(sampling.range_of(src.name(k)))
            return Group(root, members, rng, src.pivots[objs[0]])
        seg = self.segs[int(members[0].split(":")[1])]
        k = self.binding.placed.get(members[0])
        pts = src.points.get(seg.end - 1, {}).get(k) if k is not None else None
        pivot = pts.mean(axis=0) if pts is not None and len(pts) else src.states[seg.event][:3, 3]
        return Group(root, members, sampling.table_place, pivot)

    # --------------------------------------------------------------- sampling
    def draw(self, rng: np.random.Generator) -> Candidate:
        """One candidate (always the same number of draws, whatever the ranges)."""
        offsets = {g.root: rng.uniform(g.range.low, g.range.high) for g in self.groups}
        var = self.config.variation
        dq = rng.uniform(*var.robot_start, size=len(self.robot.joint_names))
        az, el = rng.uniform(*var.camera_rotation, size=2)
        move = rng.uniform(*var.camera_translation, size=3)
        q0 = start_configuration(self.source.joints[0], dq, self.robot.q_low, self.robot.q_high)
        camera = perturb_camera(self.source.camera, float(az), float(el), move, self.source.table_z)
        return Candidate(offsets, q0, camera)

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

    def static_reason(self, traj: Trajectory, X: np.ndarray, camera: TargetCamera) -> str | None:
        s = self.config.sampling
        for f in self.configs:
            i = int(np.flatnonzero(traj.source_frames == f)[-1]) if f else 0
            pairs, off, view = self._static_state(f, {k: X[i, j] for j, k in enumerate(self.ids)}, camera)
            src_pairs, src_off, src_view = self._source_state[f]
            if pairs - src_pairs:
                return "overlap"
            if off - src_off:
                return "off_table"
            if any(v < s.min_in_view <= src_view.get(k, 0.0) for k, v in view.items()):
                return "out_of_view"
        return None

    def joints(self, traj: Trajectory, q_start: np.ndarray, rng: np.random.Generator) -> np.ndarray | str:
        """IK of every observed pose, warm-started from the previous frame."""
        m = self.config.motion
        q = np.empty((len(traj), len(q_start)))
        q[0] = q_start
        for i in range(1, len(traj)):
            r = self.robot.ik(traj.states[i], q[i - 1], restarts=0)
            if not r.success:
                r = self.robot.ik(traj.states[i], q[i - 1], rng, restarts=m.ik_restarts)
                if not r.success:
                    return "unreachable"
            q[i] = r.q
        if len(q) > 1 and (np.abs(np.diff(q, axis=0)) > self.max_joint_step).any():
            return "joint_jump"
        return q

    # ------------------------------------------------------------------- plan
    def check(self, c: Candidate, rng: np.random.Generator):
        """``(trajectory, joints, object transforms)`` of a feasible candidate, else the reason."""
        skills, initial = self.transforms(c)
        start_pose = self.robot.T_base_ee(c.q_start)
        m = self.config.motion
        lifts = {row: m.lifts[0] for row, s in enumerate(self.segs) if not s.is_skill}
        for _ in range(len(m.lifts)):
            traj = assemble(self.source, skills, start_pose, lifts, m)
            X = object_transforms(self.source, traj, initial, self.ids)
            reason = self.static_reason(traj, X, c.camera)
            if reason is not None:
                return reason
            q = self.joints(traj, c.q_start, rng)
            if isinstance(q, str):
                return q
            hit = self.collisions.colliding_segments(traj, self.segs, q, X)
            if not hit:
                return traj, q, X
            if any(self.segs[k].is_skill for k in hit):
                return "collision"
            for k in hit:
                level = m.lifts.index(lifts[k]) + 1 if lifts[k] in m.lifts else len(m.lifts)
                if level >= len(m.lifts):
                    return "collision"
                lifts[k] = m.lifts[level]
        return "collision"

    def plan(self, seed: int, source_index: int, augment_index: int) -> EditPlan | PlanFailure:
        """The first feasible candidate of plan ``(seed, source_index, augment_index)``."""
        rng = np.random.default_rng([seed, source_index, augment_index])
        rejections: Counter[str] = Counter()
        for attempt in range(self.config.sampling.attempts):
            c = self.draw(rng)
            result = self.check(c, np.random.default_rng([seed, source_index, augment_index, attempt]))
            if isinstance(result, str):
                rejections[result] += 1
                continue
            traj, q, X = result
            return self._plan(seed, source_index, augment_index, attempt + 1, dict(rejections), c, traj, q, X)
        return PlanFailure(source_index, augment_index, self.config.sampling.attempts, dict(rejections))

    def _plan(self, seed, source_index, augment_index, attempts, rejections, c: Candidate, traj: Trajectory,
              q: np.ndarray, X: np.ndarray) -> EditPlan:
        src = self.source
        _, initial = self.transforms(c)
        objects = {}
        for j, s in enumerate(self.segs):
            if s.is_skill:
                objects[j] = {"object": None if s.object is None else src.name(s.object),
                              "onto": [src.name(k) for k in s.targets], "group": self.binding.skill_group.get(j)}
        return EditPlan(src.episode_id, seed, source_index, augment_index, attempts, rejections, self.ids,
                        tuple(src.name(k) for k in self.ids), {g: tuple(map(float, v)) for g, v in c.offsets.items()},
                        initial, c.q_start, c.camera, traj.segments, objects, traj.source_frames, traj.states,
                        traj.commands, traj.gripper_state, traj.gripper_action, q, X)
