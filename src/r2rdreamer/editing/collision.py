"""Collision test of an edited trajectory: the arm's surface samples (posed by FK at the edited
joints) and the object in the gripper (its points as the source shows them, moved with the
end-effector) against the other objects' lifted points at their edited poses.

Closeness the source demo itself shows is part of the demonstration (fingers closing on an
onion next to the pot): at an edited frame showing source frame ``f``, the arm (or the object
it holds) collides with an object when it comes within the margin of it and closer than
``source_slack`` less than the source's arm (or held object) came to it within
``source_window`` frames of ``f``. A deformable held object (a cloth) collides with nothing:
it drapes over what it touches, and its shape in the edit is only the source's.
Objects a skill acts on (grasped, placed onto, riding) are never obstacles during that skill.
World frame, metres.
"""

from __future__ import annotations

import numpy as np

from r2rdreamer.editing.config import MotionConfig
from r2rdreamer.editing.motion import Obstacles
from r2rdreamer.editing.segments import Segment, held_per_frame
from r2rdreamer.editing.source import EditSource
from r2rdreamer.editing.trajectory import Trajectory
from r2rdreamer.geometry.camera import transform_points
from r2rdreamer.robot.model import RobotModel


def involved(seg: Segment) -> set[int]:
    """Objects a segment acts on (never obstacles during it)."""
    return {k for k in (seg.object, *seg.targets, *seg.riders) if k is not None} if seg.is_skill else set()


class CollisionTest:
    """Args:
        source, robot: the source demo and the arm's model.
        ids: the task objects, in the order of the object-transform arrays.
        configs: source frames whose lifted points stand for the static scene until the next
            one (the first frame and the end of every placement).
    """

    def __init__(self, source: EditSource, robot: RobotModel, ids: tuple[int, ...], configs: list[int],
                 config: MotionConfig) -> None:
        self.source, self.robot, self.ids, self.configs, self.config = source, robot, ids, sorted(configs), config
        self.held, self.riders = held_per_frame(source.segments, source.num_frames)
        n = len(robot.samples.points)
        self.arm = np.linspace(0, n - 1, min(n, config.arm_samples or n)).astype(np.int64)
        self._trees: dict[tuple, Obstacles | None] = {}
        eye, n_obj = [np.eye(4)] * len(ids), len(ids)
        clearance = np.full((source.num_frames, 2, n_obj), np.inf)  # how close the source came, up to 2 margins
        for seg in source.segments:
            acting = involved(seg)
            for f in range(seg.start, seg.end):
                clearance[f] = self.distances(f, acting, source.joints[f], float(source.gripper_state[f]),
                                              np.eye(4), eye, 2 * config.collision_margin)
        w = config.source_window
        pad = np.pad(clearance, ((w, w), (0, 0), (0, 0)), constant_values=np.inf)
        self.source_clearance = np.min(np.stack([pad[i:i + len(clearance)] for i in range(2 * w + 1)]), axis=0)

    def _obstacle(self, config: int, k: int, X: np.ndarray) -> Obstacles | None:
        key = (config, k, X.tobytes())
        if key not in self._trees:
            p = self.source.points[config].get(k)
            self._trees[key] = Obstacles({k: transform_points(X, p)}) if p is not None and len(p) else None
        return self._trees[key]

    def distances(self, f: int, acting: set[int], q: np.ndarray, gripper: float, hand: np.ndarray,
                  X: np.ndarray | list[np.ndarray], bound: float) -> np.ndarray:
        """``(2, K)`` smallest distances from the arm (at ``q`` / ``gripper``; row 0) and from the
        object it holds (its source points moved by ``hand (4, 4)``, see ``Trajectory.hand``;
        row 1) to each object ``ids[j]`` moved by
        ``X[j]``, at an edited frame showing source frame ``f``; ``inf`` beyond ``bound`` and for
        objects not in play."""
        out = np.full((2, len(self.ids)), np.inf)
        h = self.held[f]
        skip = acting | {h, *self.riders[f]}
        config = max(c for c in self.configs if c <= f)
        trees = {j: t for j, k in enumerate(self.ids) if k not in skip
                 for t in [self._obstacle(config, k, X[j])] if t is not None}
        if not trees:
            return out
        samples = self.robot.samples
        T = self.robot.link_poses(q, gripper)[samples.link[self.arm]]
        arm = np.einsum("nij,nj->ni", T[:, :3, :3], samples.points[self.arm]) + T[:, :3, 3]
        src = self.source
        carried = None
        if h is not None and f in src.held_points and h not in src.deformable:  # as the source shows it, moved with the EE
            carried = transform_points(hand, src.held_points[f])
        for j, t in trees.items():
            out[0, j] = t.distance(arm, bound)
            if carried is not None:
                out[1, j] = t.distance(carried, bound)
        return out

    def hits(self, f: int, acting: set[int], q: np.ndarray, gripper: float, hand: np.ndarray,
             X: np.ndarray | list[np.ndarray]) -> set[int]:
        """Objects collided with at an edited frame showing source frame ``f`` (see the module)."""
        margin = self.config.collision_margin
        d = self.distances(f, acting, q, gripper, hand, X, margin)
        bad = ((d < margin) & (d < self.source_clearance[f] - self.config.source_slack)).any(axis=0)
        return {self.ids[j] for j in np.flatnonzero(bad)}

    def colliding_segments(self, traj: Trajectory, segs: list[Segment], q: np.ndarray, X: np.ndarray) -> set[int]:
        """Positions (in ``segs``, the parse with gaps) of the segments of ``traj`` where something
        is hit."""
        out: set[int] = set()
        hand = traj.hand(self.source.states)
        for row in traj.segments:
            acting = involved(segs[row.key])
            for i in range(row.start, row.end):
                if self.hits(int(traj.source_frames[i]), acting, q[i], float(traj.gripper_state[i]), hand[i], X[i]):
                    out.add(row.key)
                    break
        return out
