"""The co-editing config (section ``editing`` of a run config), typed and validated.

Ranges are closed intervals ``(low, high)``; translations in metres, angles in radians. Object
transform ranges are relative to each object's source pose: a sampled transform moves the
object by ``(x, y, z)`` in the world frame and turns it by ``(roll, pitch, yaw)`` about its
own centre (planar + yaw by default). A placement region (``sampling.regions``) instead
bounds where an object's centre may land in the world frame: "anywhere in this area of the
table".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.editing.segments import ParseConfig, SegmentEntry

Interval = tuple[float, float]
FALLBACK_JOINT_STEP = 0.3  # rad per frame, for joints without a velocity limit


@dataclass(frozen=True)
class TransformRange:
    """Bounds of one sampled rigid transform (world-frame offsets, angles about the pivot)."""

    x: Interval = (-0.1, 0.1)
    y: Interval = (-0.1, 0.1)
    z: Interval = (0.0, 0.0)
    roll: Interval = (0.0, 0.0)
    pitch: Interval = (0.0, 0.0)
    yaw: Interval = (-0.4, 0.4)

    def __post_init__(self) -> None:
        for name in ("x", "y", "z", "roll", "pitch", "yaw"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: low {lo} is above high {hi}")

    @property
    def low(self) -> np.ndarray:
        return np.array([self.x[0], self.y[0], self.z[0], self.roll[0], self.pitch[0], self.yaw[0]])

    @property
    def high(self) -> np.ndarray:
        return np.array([self.x[1], self.y[1], self.z[1], self.roll[1], self.pitch[1], self.yaw[1]])

    @staticmethod
    def zero() -> "TransformRange":
        return TransformRange(*[(0.0, 0.0)] * 6)

    def intersect(self, other: "TransformRange") -> "TransformRange":
        lo, hi = np.maximum(self.low, other.low), np.minimum(self.high, other.high)
        hi = np.maximum(lo, hi)
        return TransformRange(*[(float(a), float(b)) for a, b in zip(lo, hi)])


@dataclass(frozen=True)
class PlacementRegion:
    """Where an object may be placed, in the world frame: its centre (the mean of its lifted
    points at the first frame) lands uniformly in ``x`` x ``y`` (m), and it turns by ``yaw``
    (rad) about that centre, relative to its source pose (a partial point cloud has no
    absolute heading). ``yaw = None`` keeps the object's ``objects`` yaw range."""

    x: Interval
    y: Interval
    yaw: Interval | None = None

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw"):
            value = getattr(self, name)
            if value is not None and value[0] > value[1]:
                raise ValueError(f"{name}: low {value[0]} is above high {value[1]}")

    def contains(self, xy: np.ndarray, slack: float = 1e-9) -> bool:
        """Whether the world point ``xy (2,)`` lies in the region's box."""
        return bool(self.x[0] - slack <= xy[0] <= self.x[1] + slack and self.y[0] - slack <= xy[1] <= self.y[1] + slack)


AXES = ("x", "y")


@dataclass(frozen=True)
class OrderRule:
    """Two objects whose order along a world axis every edit keeps: at the first frame the
    centre of ``first``'s points lies at a smaller ``axis`` coordinate (``x`` or ``y``, world
    frame) than ``second``'s. For objects that look alike: a demo that moves "the left one"
    must still show the same one on the left, or the image no longer says which one moves."""

    first: str
    second: str
    axis: str = "y"

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ValueError(f"axis must be one of {AXES}, got {self.axis!r}")
        if self.first == self.second:
            raise ValueError(f"first and second are the same object, {self.first!r}")

    def holds(self, first_xy: np.ndarray, second_xy: np.ndarray) -> bool:
        """Whether the world points ``first_xy (2,)`` and ``second_xy (2,)`` are in order."""
        i = AXES.index(self.axis)
        return bool(first_xy[i] < second_xy[i])


@dataclass(frozen=True)
class SamplingConfig:
    """Attributes:
        objects: object name (or ``default``) -> its transform range.
        table_place: range of a placement on the table that no later skill ties to another
            object (default: none, the object goes where the source put it in the world).
        attempts: candidates drawn per plan before giving up.
        clearance: smallest gap kept between two object footprints (m).
        footprint_cell: grid cell of the footprint test (m).
        min_in_view: fraction of each object's points that must project into the image.
        table: ``(x_min, x_max, y_min, y_max)`` of the support surface (world, m); None =
            estimated from the source's environment points on the support plane.
        regions: object name -> world-frame placement region of its initial pose (replaces
            that object's x / y range; see ``PlacementRegion``). A group of objects that move
            together is placed by its first object's region; every object with a region must
            end inside it (else ``out_of_region``).
        order: pairs of objects whose order along a world axis every edit keeps at the first
            frame (see ``OrderRule``; else ``out_of_order``).
        placement_tries: placements drawn inside the sampler per candidate until one passes the
            static tests (out_of_region, out_of_order, overlap, off_table, out_of_view); these
            draws cost no candidate, only their rejections are counted.
    """

    objects: dict[str, TransformRange] = field(default_factory=lambda: {"default": TransformRange()})
    table_place: TransformRange = field(default_factory=TransformRange.zero)
    attempts: int = 50
    clearance: float = 0.01
    footprint_cell: float = 0.005
    min_in_view: float = 0.95
    table: tuple[float, float, float, float] | None = None
    regions: dict[str, PlacementRegion] = field(default_factory=dict)
    order: tuple[OrderRule, ...] = ()
    placement_tries: int = 100

    def __post_init__(self) -> None:
        if self.attempts < 1:
            raise ValueError(f"attempts must be at least 1, got {self.attempts}")
        if self.placement_tries < 1:
            raise ValueError(f"placement_tries must be at least 1, got {self.placement_tries}")

    def range_of(self, name: str) -> TransformRange:
        return self.objects.get(name, self.objects.get("default", TransformRange()))


@dataclass(frozen=True)
class MotionConfig:
    """Attributes:
        lifts: extra transit heights tried in turn when a motion segment collides (m).
        collision_margin: the arm or a held object closer than this to another object's
            points collides (m), unless the source came about as close: within
            ``source_window`` frames of the shown source frame, closer than the edit plus
            ``source_slack`` (m).
        arm_samples: arm surface samples checked per frame (0 = all of the model's; fewer
            leave gaps a thin object can slip through).
        rot_weight: metres per radian when measuring path length for retiming.
        min_frames: shortest regenerated motion segment.
        max_joint_step: largest allowed change of any joint between consecutive frames (rad);
            None = each joint's URDF velocity limit over the demo's frame rate (or
            ``FALLBACK_JOINT_STEP`` where the URDF gives none).
        ik_restarts: random restarts when the warm-started IK of a frame fails.
        retime_rounds: times a regenerated motion whose joints would step more than
            ``max_joint_step`` is slowed down (stretched by the excess) and solved again
            before the candidate is rejected (``joint_jump``); 0 = reject at once.
        grip_symmetry: axis of the end-effector frame about which the gripper is symmetric
            under a half turn (a parallel-jaw gripper: its approach axis, ``[0, 0, 1]`` for the
            Panda's TCP). Each carry (a grasp, the motion and the placement that follows) then
            uses whichever of the two equivalent orientations keeps the arm's joints nearer the
            source's and inside their limits. None = never turn the grasp.
    """

    lifts: tuple[float, ...] = (0.0, 0.04, 0.08)
    collision_margin: float = 0.008
    source_window: int = 3
    source_slack: float = 0.004
    arm_samples: int = 0
    rot_weight: float = 0.1
    min_frames: int = 3
    max_joint_step: float | None = None
    ik_restarts: int = 4
    retime_rounds: int = 3
    grip_symmetry: tuple[float, float, float] | None = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if not self.lifts:
            raise ValueError("lifts needs at least one transit height")
        if self.retime_rounds < 0:
            raise ValueError(f"retime_rounds must be at least 0, got {self.retime_rounds}")
        if self.grip_symmetry is not None and not np.linalg.norm(self.grip_symmetry) > 0:
            raise ValueError("grip_symmetry must be a non-zero axis or null")


@dataclass(frozen=True)
class VariationConfig:
    """Variation beyond object placement.

    Attributes:
        robot_start: per-joint offset range of the robot's start configuration (rad).
        camera_translation: range of the target camera's offset along each world axis (m).
        camera_rotation: range of the target camera's turn about its look-at point on the
            table, in azimuth and elevation (rad).
    """

    robot_start: Interval = (-0.1, 0.1)
    camera_translation: Interval = (0.0, 0.0)
    camera_rotation: Interval = (0.0, 0.0)


@dataclass(frozen=True)
class EditConfig:
    """Attributes:
        parse: automatic skill parsing thresholds.
        segments: a manual parse (``editing.segments``; see ``manual_segments``), or None.
    """

    parse: ParseConfig = ParseConfig()
    segments: tuple[SegmentEntry, ...] | None = None
    sampling: SamplingConfig = SamplingConfig()
    motion: MotionConfig = MotionConfig()
    variation: VariationConfig = VariationConfig()

    @classmethod
    def from_dict(cls, data: Any, where: str = "editing") -> "EditConfig":
        return from_mapping(cls, data, where)
