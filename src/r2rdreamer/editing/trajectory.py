"""Assemble an edited trajectory from the source demo and the skills' transforms.

Skill frames keep their source timing and are moved rigidly by their skill's transform ``M``
(eq. 3: ``T_ee_edit = M T_ee_src`` for both the observed pose and the commanded one). Motion
segments are regenerated from the pose the previous skill's last action sends the arm to, to
the pose the source arm was in as the next skill began (moved by that skill's transform): a
lift-transfer-lower path retimed at the source segment's speed. The segment after the last
skill follows it rigidly. Observed poses in a regenerated motion track the previous frame's
command the way a position servo does: the tracking error the source showed as the skill
ended (its arm lags its command) shrinks by ``TRACKING_DECAY`` per frame, so the observed
arm neither jumps to the command nor stalls, and observation and action stay consistent
across segment boundaries.

A skill may also be done with the gripper turned by ``F`` in its own frame (a parallel gripper
is the same under a half turn about its approach axis): ``T_ee_edit = M T_ee_src F``. The
object in hand still follows the hand, not the turn: ``X_h(t) = T_ee_edit(t) F^-1
T_ee_src(s(t))^-1`` with ``s(t)`` the source frame edited frame ``t`` shows; objects riding on
it follow it; a released object keeps the transform it had at release.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.editing.config import MotionConfig
from r2rdreamer.editing.motion import path_length, retimed_frames, transit, transit_pieces
from r2rdreamer.editing.segments import GRASP, MOTION, PLACE, Segment, held_per_frame
from r2rdreamer.editing.source import EditSource
from r2rdreamer.core.errors import InputError

TRACKING_DECAY = 0.5  # share of the observed pose's tracking error left after each motion frame


@dataclass(frozen=True)
class EditedSegment:
    """One segment of the edited demo: edited frames ``[start, end)`` showing source frames
    ``[source_start, source_end)``; ``key`` is its position in ``with_gaps(parse)``, ``lift``
    the extra transit height of a regenerated motion (None: not regenerated)."""

    kind: str
    start: int
    end: int
    source_start: int
    source_end: int
    key: int
    lift: float | None = None


@dataclass(frozen=True)
class Trajectory:
    """Per edited frame: ``source_frames (T',)``, observed ``states`` and commanded ``commands``
    ``(T', 4, 4)``, ``gripper_state`` / ``gripper_action (T',)``, ``turns (T', 4, 4)`` the
    gripper's turn ``F`` in the end-effector frame; and the segment table."""

    source_frames: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    gripper_state: np.ndarray
    gripper_action: np.ndarray
    segments: tuple[EditedSegment, ...]
    turns: np.ndarray

    def __len__(self) -> int:
        return len(self.source_frames)

    def hand(self, source_states: np.ndarray) -> np.ndarray:
        """``(T', 4, 4)`` the world transform a rigidly held object gets at each frame:
        ``T_ee_edit F^-1 T_ee_src(s(t))^-1``."""
        inv_turns = np.linalg.inv(self.turns)
        return self.states @ inv_turns @ np.linalg.inv(source_states[self.source_frames])


def with_gaps(segments: tuple[Segment, ...]) -> list[Segment]:
    """The parse with an empty motion segment before every skill that follows a skill (or
    opens the demo), so every skill is reached by a motion."""
    out: list[Segment] = []
    for s in segments:
        if s.is_skill and (not out or out[-1].is_skill):
            held = out[-1].object if out and out[-1].kind == GRASP else None
            out.append(Segment(MOTION, s.start, s.start, held=held))
        out.append(s)
    return out


def mean_motion_speed(source: EditSource, rot_weight: float) -> float:
    """Source path length per frame over its motion segments (m / frame)."""
    length = frames = 0.0
    for s in source.segments:
        if s.kind == MOTION and s.end - s.start > 1:
            length += path_length(source.states[s.start:s.end], rot_weight)
            frames += s.end - s.start - 1
    return length / frames if frames and length > 0.02 else 0.01


def carries(segments: list[Segment]) -> list[int | None]:
    """Per position of ``with_gaps(parse)``: the carry it belongs to (a grasp, what follows it
    up to and including the next placement; a placement without a grasp is a carry of its
    own), or None for a motion with an empty hand. Skills of one carry share the gripper's
    turn, so the object keeps its pose in the hand."""
    out: list[int | None] = []
    current: int | None = None
    count = 0
    for s in segments:
        if s.kind == GRASP or (s.kind == PLACE and current is None):
            current, count = count, count + 1
        out.append(current)
        if s.kind == PLACE:
            current = None
    return out


def assemble(source: EditSource, skill_T: dict[int, np.ndarray], start_pose: np.ndarray, lifts: dict[int, float],
             config: MotionConfig, turns: dict[int, np.ndarray] | None = None,
             stretch: dict[int, float] | None = None) -> Trajectory:
    """The edited trajectory.

    Args:
        skill_T: position in ``with_gaps(source.segments)`` of a skill -> ``(4, 4)`` world
            transform of that skill.
        start_pose: ``T_world_ee`` of the robot's (edited) start configuration.
        lifts: position of a motion -> extra transit height (default ``config.lifts[0]``).
        turns: position of a skill -> ``(4, 4)`` turn ``F`` of the gripper in its own frame
            (default: none).
        stretch: position of a motion -> factor on its retimed length in frames (>= 1 slows
            it down; default 1).
    """
    segs = with_gaps(source.segments)
    if not any(s.is_skill for s in segs):
        raise InputError("no grasp or placement found in the source demo: nothing to co-edit", source.episode_id)
    turns, stretch = turns or {}, stretch or {}
    eye = np.eye(4)
    speed = mean_motion_speed(source, config.rot_weight)
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []  # (source frames, states, commands, turn)
    rows: list[EditedSegment] = []
    prev_cmd, last_T, last_F, t = np.asarray(start_pose, dtype=np.float64), None, eye, 0
    prev_state = prev_cmd
    for j, s in enumerate(segs):
        nxt = next((k for k in range(j + 1, len(segs)) if segs[k].is_skill), None)
        if s.is_skill or nxt is None:  # a skill, or the tail that follows the last skill rigidly
            M = skill_T[j] if s.is_skill else last_T
            F = turns.get(j, eye) if s.is_skill else last_F
            frames = np.arange(s.start, s.end)
            states, cmds = M @ source.states[frames] @ F, M @ source.commands[frames] @ F
            lift = None
            last_T, last_F = M, F
        else:
            B = segs[nxt]
            F = turns.get(nxt, eye)  # a motion carrying an object shares its carry's turn
            p_end = skill_T[nxt] @ source.states[B.start] @ F  # where the source arm was as the skill began
            lift = lifts.get(j, config.lifts[0])
            src_z = source.states[s.start:s.end, 2, 3].max() if s.end > s.start else -np.inf
            z = max(prev_cmd[2, 3], p_end[2, 3], src_z) + lift
            new_length = sum(p[2] for p in transit_pieces(prev_cmd, p_end, z, config.rot_weight))
            if s.end == s.start and new_length < 1e-3:
                continue
            src_length = path_length(source.states[s.start:s.end + 1], config.rot_weight)
            n = retimed_frames(src_length, s.end - s.start, new_length, speed, config.min_frames)
            n = int(np.ceil(n * stretch.get(j, 1.0)))
            cmds = transit(prev_cmd, p_end, z, n, config.rot_weight)
            states = tracking(np.concatenate([prev_cmd[None], cmds[:-1]]), prev_cmd, prev_state)
            frames = np.minimum(s.start + (np.arange(n) * (s.end - s.start)) // n, max(s.start, s.end - 1))
            frames = np.minimum(frames, source.num_frames - 1)
        if len(frames) == 0:
            continue
        parts.append((frames, states, cmds, np.broadcast_to(F, (len(frames), 4, 4))))
        rows.append(EditedSegment(s.kind, t, t + len(frames), s.start, s.end, j, lift))
        t += len(frames)
        prev_cmd, prev_state = cmds[-1], states[-1]
    src = np.concatenate([p[0] for p in parts]).astype(np.int64)
    return Trajectory(src, np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts]),
                      source.gripper_state[src].copy(), source.gripper_action[src].copy(), tuple(rows),
                      np.concatenate([p[3] for p in parts]))


def tracking(sent: np.ndarray, T_cmd: np.ndarray, T_obs: np.ndarray, decay: float = TRACKING_DECAY) -> np.ndarray:
    """Observed poses ``(N, 4, 4)`` of an arm following the poses ``sent`` it was last sent,
    starting with the tracking error ``E = T_cmd^-1 T_obs`` (observed ``T_obs`` while
    commanded ``T_cmd``): frame ``k`` observes ``sent[k] E^(decay^(k+1))`` (the error's
    translation and rotation vector scaled, in the command's frame)."""
    E = np.linalg.solve(T_cmd, T_obs)
    rotvec = Rotation.from_matrix(E[:3, :3]).as_rotvec()
    if np.linalg.norm(rotvec) < 1e-9 and np.linalg.norm(E[:3, 3]) < 1e-9:
        return sent
    w = decay ** np.arange(1, len(sent) + 1)
    err = np.tile(np.eye(4), (len(sent), 1, 1))
    err[:, :3, :3] = Rotation.from_rotvec(w[:, None] * rotvec).as_matrix()
    err[:, :3, 3] = w[:, None] * E[:3, 3]
    return sent @ err


def object_transforms(source: EditSource, traj: Trajectory, initial: dict[int, np.ndarray],
                      ids: tuple[int, ...]) -> np.ndarray:
    """``(T', K, 4, 4)`` world transform of each object ``ids[k]`` at every edited frame,
    applied to the points lifted at that frame's source frame."""
    held, riders = held_per_frame(source.segments, source.num_frames)
    X = {k: initial[k] for k in ids}
    out = np.empty((len(traj), len(ids), 4, 4))
    hand = traj.hand(source.states)
    for i, f in enumerate(traj.source_frames):
        h = held[f]
        if h is not None and h in X:
            Xh = hand[i]
            X[h] = Xh
            for r in riders[f]:
                if r in X:
                    X[r] = Xh
        for j, k in enumerate(ids):
            out[i, j] = X[k]
    return out
