"""Task definition: objects, placement regions, a scripted expert and a success check.

Object poses are ``T_world_obj (4, 4)`` of each object's body frame (origin at the footprint
centre, z up); a resting object stands on the table plane z = 0 at ``resting_z``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.sim.cloth import ClothSpec
from r2rdreamer.sim.expert import Waypoint

EVALUATION_SEED = 20_260_000  # evaluation configurations are drawn from seeds EVALUATION_SEED + i
NUM_EVALUATION = 32
OUTSIDE_SOURCE_TRIES = 100  # draws per object for a held-out pose outside its source region
PLACEMENTS = ("source", "workspace", "evaluation")
UPRIGHT_COS = 0.95  # an object stands upright while its z axis is within about 18 degrees of vertical


@dataclass(frozen=True)
class Region:
    """Axis-aligned placement box on the table (world frame, metres / radians)."""

    x: tuple[float, float]
    y: tuple[float, float]
    yaw: tuple[float, float] = (0.0, 0.0)

    def contains(self, xy: np.ndarray) -> bool:
        return self.x[0] <= xy[0] <= self.x[1] and self.y[0] <= xy[1] <= self.y[1]

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        return (float(rng.uniform(*self.x)), float(rng.uniform(*self.y)), float(rng.uniform(*self.yaw)))


@dataclass(frozen=True)
class Geom:
    """One primitive of an object, in the object's frame (MuJoCo sizes: half extents / radius)."""

    type: str  # box | sphere | cylinder | capsule
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)  # xyz, radians
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)


@dataclass(frozen=True)
class SimObject:
    """A task object. ``fixture`` objects do not move during an episode (mocap bodies)."""

    name: str
    label: int  # mask id, 1..K
    geoms: tuple[Geom, ...]
    resting_z: float  # body origin height above the table when resting
    radius: float  # footprint radius for overlap checks
    source: Region
    workspace: Region  # evaluation placements: inside the workspace, outside the source region
    mass: float = 0.1
    fixture: bool = False
    friction: float = 1.2
    torsional_friction: float = 0.01  # metres: resists twisting in a pinch grasp
    cloth: ClothSpec | None = None  # a deformable object: no geoms, its pose places the flat cloth


def pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    T[:3, 3] = (x, y, z)
    return T


def by_position(poses: Mapping[str, np.ndarray], groups: Iterable[Sequence[str]]) -> dict[str, np.ndarray]:
    """``poses`` (``{name: T_world_obj (4, 4)}``) with each group's names given out by world y:
    the group's first name gets the pose at the smallest y, and so on (the labels an image can
    give look-alike objects). Names in no group keep their poses."""
    out = dict(poses)
    for names in groups:
        ranked = sorted((poses[n] for n in names), key=lambda T: float(T[1, 3]))
        out.update(zip(names, ranked))
    return out


def yaw_of(T: np.ndarray) -> float:
    return float(np.arctan2(T[1, 0], T[0, 0]))


@dataclass
class Task(ABC):
    """Subclasses set the class attributes and implement ``expert`` and ``success``."""

    name: str = ""
    instruction: str = ""
    objects: tuple[SimObject, ...] = field(default_factory=tuple)
    fps: float = 10.0
    settle_s: float = 0.3  # objects (and cloth) settle this long before the first frame
    # raised whenever the expert, the placement checks or the evaluation set change, so a result
    # recorded under an earlier definition is told apart (policy cells record it)
    revision: int = 1

    def object(self, name: str) -> SimObject:
        return next(o for o in self.objects if o.name == name)

    def sample_poses(self, rng: np.random.Generator, placement: str = "source", tries: int = 1000) -> dict[str, np.ndarray]:
        """Initial object poses with no two footprints overlapping (5 mm clearance).

        ``placement``: ``source`` draws each object in its source region (where a source demo
        is recorded), ``workspace`` anywhere in its workspace region (demos a person spreads
        over the table), ``evaluation`` in its workspace region but outside its source region
        (the held-out configurations)."""
        if placement not in PLACEMENTS:
            raise ValueError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
        for _ in range(tries):
            poses: dict[str, np.ndarray] = {}
            for obj in self.objects:
                region = obj.source if placement == "source" else obj.workspace
                for _ in range(OUTSIDE_SOURCE_TRIES):
                    x, y, yaw = region.sample(rng)
                    if placement != "evaluation" or not obj.source.contains(np.array([x, y])):
                        break
                else:  # a held-out configuration never falls back inside the source region
                    raise RuntimeError(f"{self.name}: {obj.name}'s workspace left no draw outside its source region "
                                       f"in {OUTSIDE_SOURCE_TRIES} tries (the task's regions are wrong)")
                poses[obj.name] = pose(x, y, obj.resting_z, yaw)
            if self._separated(poses) and self.valid(poses):
                return poses
        raise RuntimeError(f"{self.name}: no collision-free placement found in {tries} tries")

    def _separated(self, poses: dict[str, np.ndarray]) -> bool:
        names = list(poses)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                gap = np.linalg.norm(poses[a][:2, 3] - poses[b][:2, 3])
                if gap < self.object(a).radius + self.object(b).radius + 0.005:
                    return False
        return True

    def valid(self, poses: dict[str, np.ndarray]) -> bool:
        """Task-specific placement constraints (override)."""
        return True

    def look_alikes(self) -> list[tuple[str, ...]]:
        """Groups of two or more objects with the same geoms (shape, size and colour), in the
        task's object order: an image cannot tell them apart, so a task must not depend on
        which of them is which (cloths are not compared)."""
        groups: dict[tuple[Geom, ...], list[str]] = {}
        for obj in self.objects:
            if obj.cloth is None:
                groups.setdefault(obj.geoms, []).append(obj.name)
        return [tuple(names) for names in groups.values() if len(names) > 1]

    def by_position(self, poses: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``poses`` with the look-alikes' names given out by world y (``by_position``)."""
        return by_position(poses, self.look_alikes())

    def evaluation_set(self) -> list[dict[str, np.ndarray]]:
        """The 32 held-out configurations (fixed seeds; outside every object's source region)."""
        return [self.sample_poses(np.random.default_rng(EVALUATION_SEED + i), "evaluation")
                for i in range(NUM_EVALUATION)]

    @abstractmethod
    def expert(self, poses: dict[str, np.ndarray], T_world_ee_start: np.ndarray) -> list[Waypoint]:
        """Waypoints that solve the task from the given initial object poses."""

    @abstractmethod
    def success(self, state: "SimState") -> tuple[bool, str]:
        """(solved, reason) from the simulator state at the end of an episode."""

    def stages(self, state: "SimState") -> dict[str, bool]:
        """The task's sub-goals in the expert's order, each checked on its own on the current
        state (``{name: holds}``): the progress measure of a rollout that does not solve the
        task. Tasks override it; the default has one stage, the success check."""
        return {"solved": self.success(state)[0]}


class SimState:
    """Read-only view of the simulator for success checks (object poses and contacts)."""

    def __init__(self, env) -> None:  # env: r2rdreamer.sim.env.TabletopEnv
        self._env = env

    def pose(self, name: str) -> np.ndarray:
        return self._env.object_pose(name)

    def upright(self, name: str) -> bool:
        """Whether the object's z axis is within ``UPRIGHT_COS`` of vertical (it has not toppled)."""
        return bool(self.pose(name)[2, 2] >= UPRIGHT_COS)

    def touching(self, a: str, b: str) -> bool:
        """Whether objects ``a`` and ``b`` (or ``"table"``) are in contact."""
        return self._env.in_contact(a, b)

    def cloth_vertices(self, name: str) -> np.ndarray:
        """``(N, 3)`` world positions of a cloth's vertices."""
        return self._env.cloths[name].vertices(self._env.world.data)

    def touched_geoms(self, a: str, b: str) -> set[str]:
        """Names of ``b``'s geoms (``<b>_g<i>``) that ``a`` touches."""
        return self._env.contact_geoms(a, b)
