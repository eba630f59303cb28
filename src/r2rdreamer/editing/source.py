"""What co-editing needs from one source demo, gathered once: the arm's trajectory (states and
commands as world-frame EE poses), the skill parse, the task objects' lifted points at the
parse's key frames, and the support surface the objects stand on.

An ``EditSource`` is plain arrays (picklable): worker processes plan from it without reading
the video again. Frames are source frame indices; poses ``T_world_ee (4, 4)``; metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.editing.config import EditConfig, SamplingConfig
from r2rdreamer.editing.lookalike import ObjectLook, object_look, order_warnings
from r2rdreamer.editing.segments import Segment, held_per_frame, manual_segments, parse_segments
from r2rdreamer.core.episode import Episode, RobotDescription
from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import TargetCamera
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.scene.source import SourceScene

MAX_KEY_POINTS = 1500  # lifted points kept per object and key frame (the checks need shape, not detail)
DEFORMABLE_SPREAD_M = 0.03


@dataclass(frozen=True)
class EditSource:
    """Attributes:
        states: ``(T, 4, 4)`` measured EE poses; commands: ``(T, 4, 4)`` the EE pose each
            action asks for (the action of frame t, decoded).
        gripper_state, gripper_action: ``(T,)`` in [0, 1] (observed / commanded).
        joints: ``(T, J)`` source joint positions.
        points: key frame -> object id -> ``(N, 3)`` world points lifted at that frame.
        held_points: frame -> ``(N, 3)`` world points of the object in the gripper at that frame
            (as the source shows it: a deformable object hangs as it really did).
        deformable: held objects whose points do not move rigidly with the end-effector (a
            cloth): their centre, in the end-effector frame, wanders more than
            ``DEFORMABLE_SPREAD_M`` while held.
        pivots: object id -> ``(3,)`` the centre its sampled rotation turns about (frame 0).
        table: ``(x_min, x_max, y_min, y_max)`` of the support surface at height ``table_z``, as
            estimated from the environment points (``editing.sampling.table`` overrides it).
        camera: the source camera (frame 0).
        looks: object id -> its colour and size at frame 0 (``editing.lookalike``).
    """

    episode_id: str
    fps: float
    object_names: dict[int, str]
    states: np.ndarray
    commands: np.ndarray
    gripper_state: np.ndarray
    gripper_action: np.ndarray
    joints: np.ndarray
    segments: tuple[Segment, ...]
    points: dict[int, dict[int, np.ndarray]]
    held_points: dict[int, np.ndarray]
    deformable: frozenset[int]
    pivots: dict[int, np.ndarray]
    table: tuple[float, float, float, float]
    table_z: float
    camera: TargetCamera
    robot: RobotDescription
    action_spec: ActionSpec
    looks: dict[int, ObjectLook] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return len(self.states)

    def name(self, k: int) -> str:
        return self.object_names.get(k, f"object {k}")

    def order_warnings(self, sampling: SamplingConfig) -> list[str]:
        """A line per pair of look-alike objects the demo moves one of and no order rule of
        ``sampling`` names (``editing.lookalike.order_warnings``)."""
        moved = sorted({s.object for s in self.segments if s.is_skill and s.object is not None})
        ordered = {frozenset((r.first, r.second)) for r in sampling.order}
        names = {k: self.name(k) for k in self.looks}
        return order_warnings(self.looks, names, self.pivots, moved, ordered)

    def key_frame_at_or_before(self, t: int) -> int:
        return max(f for f in self.points if f <= t)

    @classmethod
    def from_scene(cls, scene: SourceScene, config: EditConfig = EditConfig()) -> "EditSource":
        """Read the key frames of ``scene`` (prepared or not) and parse the demo."""
        ep = scene.episode
        states = np.asarray(ep.robot.T_world_ee, dtype=np.float64)
        commands, gripper_action = source_commands(ep, scene.robot)
        n = ep.num_frames
        grip_state = np.asarray(ep.robot.gripper if ep.robot.gripper is not None else gripper_action, dtype=np.float64)
        cache: dict[int, dict[int, np.ndarray]] = {}
        looks: dict[int, ObjectLook] = {}

        def object_points(t: int) -> dict[int, np.ndarray]:
            if t not in cache:
                lifted = {k: p for k, p in scene.objects(t).items() if len(p)}
                cache[t] = {k: _thin(p.points) for k, p in lifted.items()}
                if t == 0:
                    looks.update({k: object_look(p.points, p.colors) for k, p in lifted.items()})
            return cache[t]

        if config.segments is not None:
            ids = {name: k for k, name in ep.object_names.items()}
            segments = manual_segments(list(config.segments), n, ids)
        else:
            segments = parse_segments(states, gripper_action, object_points, config.parse)
        for t in sorted({0} | {f for s in segments if s.is_skill for f in (s.start, s.event, s.end - 1)}):
            object_points(t)
        keys = dict(sorted(cache.items()))
        held_points = {}
        for t, k in enumerate(held_per_frame(tuple(segments), n)[0]):
            p = None if k is None else (keys[t] if t in keys else object_points(t)).get(k)
            if p is not None and len(p):
                held_points[t] = p
            if t not in keys:
                cache.pop(t, None)
        deformable = _deformable(held_per_frame(tuple(segments), n)[0], held_points, states)
        pivots = {k: p.mean(axis=0) for k, p in cache[0].items()}
        env = scene.background if scene.prepared and scene.background is not None else scene.frame(0).lifted.environment
        table_z, table = support_surface(env.points)
        cam = scene.camera
        camera = TargetCamera(np.asarray(cam.K), np.asarray(cam.T_world_cam[0]), tuple(cam.image_size))
        return cls(ep.episode_id, float(ep.fps), dict(ep.object_names), states, commands, grip_state, gripper_action,
                   np.asarray(ep.robot.joint_positions, dtype=np.float64), tuple(segments),
                   keys, held_points, deformable, pivots, table, table_z, camera, ep.robot.description,
                   ep.action_spec, looks)


def _thin(points: np.ndarray) -> np.ndarray:
    return np.asarray(points[:: max(1, -(-len(points) // MAX_KEY_POINTS))], dtype=np.float64)


def _deformable(held: list[int | None], held_points: dict[int, np.ndarray], states: np.ndarray) -> frozenset[int]:
    """Held objects whose points' centre moves in the end-effector frame while held."""
    centres: dict[int, list[np.ndarray]] = {}
    for t, p in held_points.items():
        centres.setdefault(held[t], []).append(np.linalg.solve(states[t], np.r_[p.mean(axis=0), 1.0])[:3])
    out = set()
    for k, c in centres.items():
        c = np.asarray(c)
        if len(c) > 2 and (np.percentile(c, 95, axis=0) - np.percentile(c, 5, axis=0)).max() > DEFORMABLE_SPREAD_M:
            out.add(k)
    return frozenset(out)


def source_commands(episode: Episode, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """The EE pose ``(T, 4, 4)`` and gripper ``(T,)`` each source action commands."""
    spec = episode.action_spec
    where = f"{episode.episode_id}: action_spec"
    if spec.kind == "ee_pose_absolute":
        if spec.frame != "world":
            raise InputError(f"co-editing needs EE poses in the world frame, not {spec.frame!r}", where)
        T, g = spec.decode(episode.actions)
    elif spec.kind == "joint_position":
        names = list(spec.joint_names)
        if names != list(robot.joint_names):
            raise InputError(f"action joints {names} differ from the robot's {list(robot.joint_names)}", where)
        T = np.stack([robot.T_base_ee(q) for q in np.asarray(episode.actions)[:, :len(names)]])
        g = np.asarray(episode.actions)[:, -1] if spec.gripper else None
    else:
        raise InputError("co-editing needs to know what the actions mean (ee_pose_absolute or joint_position); "
                         "describe them with --calibration (its action_spec field)", where)
    if g is None:
        g = episode.robot.gripper if episode.robot.gripper is not None else np.zeros(len(T))
    return T, np.asarray(g, dtype=np.float64)


def support_surface(points: np.ndarray, bin_m: float = 0.005, band_m: float = 0.01) -> tuple[float, tuple[float, float, float, float]]:
    """The horizontal plane most environment points lie on (the table) and its extent.

    Args:
        points: ``(N, 3)`` world-frame environment points (z up).
    Returns:
        ``(z, (x_min, x_max, y_min, y_max))``: the plane's height and the 1st-99th percentile
        box of the points within ``band_m`` of it (m).
    """
    z = points[:, 2]
    if len(z) < 100:
        raise InputError("too few environment points to find the table; set editing.sampling.table", "editing")
    edges = np.arange(z.min(), z.max() + 2 * bin_m, bin_m)
    counts, edges = np.histogram(z, edges)
    z0 = float(edges[np.argmax(counts)] + bin_m / 2)
    on = points[np.abs(z - z0) < band_m]
    lo, hi = np.percentile(on[:, :2], 1, axis=0), np.percentile(on[:, :2], 99, axis=0)
    return z0, (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
