"""A synthetic RGB-D episode with exact geometry, for trying the I/O path without a robot.

Two boxes stand on a checkered table; box 1 is picked up, carried and put down along an
end-effector trajectory. Frames are ray-cast analytically from a calibrated pinhole camera,
so depth, masks, ``K`` and ``T_world_cam`` agree exactly. The scene has no arm (no URDF, zero
joints). Frames are rendered on access, so long episodes cost no memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.core.actions import ActionSpec
from r2rdreamer.core.episode import CameraStream, Episode, Provenance, RobotDescription, RobotStream
from r2rdreamer.core.frames import LoaderFrames
from r2rdreamer.geometry.camera import look_at

TABLE_HALF = 0.6  # metres; pixels beyond the table edge have no depth return


@dataclass(frozen=True)
class Box:
    label: int
    half_extents: np.ndarray  # (3,) metres
    colour: np.ndarray  # (3,) uint8-range floats


def render(K: np.ndarray, T_world_cam: np.ndarray, size: tuple[int, int], boxes: list[Box],
           T_world_boxes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray-cast the table and boxes; returns rgb ``uint8 (H, W, 3)``, depth ``float32 (H, W)`` m, labels ``uint16 (H, W)``."""
    w, h = size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)  # z = 1
    R, o = T_world_cam[:3, :3], T_world_cam[:3, 3]
    d = d_cam @ R.T
    depth = np.full((h, w), np.inf)
    rgb = np.zeros((h, w, 3))
    labels = np.zeros((h, w), np.uint16)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_plane = -o[2] / d[..., 2]
    p = o + t_plane[..., None] * d
    on_table = (t_plane > 0) & (np.abs(p[..., 0]) < TABLE_HALF) & (np.abs(p[..., 1]) < TABLE_HALF)
    checker = ((np.floor(p[..., 0] / 0.05) + np.floor(p[..., 1] / 0.05)) % 2)[..., None]
    depth[on_table] = t_plane[on_table]
    rgb[on_table] = (np.array([150.0, 130.0, 110.0]) + 40.0 * checker)[on_table]
    light = np.array([0.3, -0.4, 0.87])
    for box, T_world_box in zip(boxes, T_world_boxes):
        Rb, ob = T_world_box[:3, :3], T_world_box[:3, 3]
        o_b, d_b = (o - ob) @ Rb, d @ Rb  # ray in the box frame
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-box.half_extents - o_b) / d_b
            t2 = (box.half_extents - o_b) / d_b
        t_near = np.minimum(t1, t2)
        t_in, axis = t_near.max(axis=-1), t_near.argmax(axis=-1)
        t_out = np.maximum(t1, t2).min(axis=-1)
        hit = (t_in <= t_out) & (t_in > 0) & (t_in < depth)
        normal_world = Rb[:, axis].transpose(1, 2, 0) * -np.sign(np.take_along_axis(d_b, axis[..., None], -1))
        shade = 0.55 + 0.45 * np.abs(normal_world @ light)
        depth[hit] = t_in[hit]
        rgb[hit] = (box.colour * shade[..., None])[hit]
        labels[hit] = box.label
    depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    return np.clip(rgb, 0, 255).astype(np.uint8), depth, labels


def sample_episode(num_frames: int = 48, size: tuple[int, int] = (160, 120), fps: float = 10.0,
                   seed: int = 0, episode_id: str = "episode_000000") -> Episode:
    """A pick-and-place episode of box 1 next to box 2, seen by one static camera ``front``.

    ``seed`` moves the boxes' start positions (uniform within +-5 cm).
    """
    rng = np.random.default_rng(seed)
    w, h = size
    f = 0.9 * w
    K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
    T_world_cam = look_at(np.array([0.9, 0.0, 0.7]), np.array([0.0, 0.0, 0.05]))
    boxes = [Box(1, np.array([0.03, 0.03, 0.03]), np.array([200.0, 40.0, 40.0])),
             Box(2, np.array([0.05, 0.08, 0.04]), np.array([40.0, 60.0, 200.0]))]
    start = np.array([0.0, -0.15, 0.03]) + np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
    goal = np.array([0.05, 0.18, 0.03]) + np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
    box2 = np.eye(4)
    box2[:3, 3] = np.array([-0.05, 0.02, 0.04]) + np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
    T_ee, grip, T_box1 = _pick_place(start, goal, num_frames)
    ee_rot = Rotation.from_euler("x", np.pi).as_matrix()  # gripper pointing down
    T_world_ee = T_ee.copy()
    T_world_ee[:, :3, :3] = ee_rot

    @lru_cache(maxsize=2)  # rgb, depth and mask of frame t come from one ray cast
    def frame(t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return render(K, T_world_cam, size, boxes, [T_box1[t], box2])

    cam = CameraStream(
        name="front",
        rgb=LoaderFrames(num_frames, lambda t: frame(t)[0], (h, w, 3), np.uint8),
        K=K,
        T_world_cam=T_world_cam,
        depth=LoaderFrames(num_frames, lambda t: frame(t)[1], (h, w), np.float32),
        masks=LoaderFrames(num_frames, lambda t: frame(t)[2], (h, w), np.uint16),
    )
    spec = ActionSpec()
    robot = RobotStream(RobotDescription(name="synthetic_gripper"), np.zeros((num_frames, 0)), T_world_ee, grip)
    return Episode(
        episode_id=episode_id, task="put the red cube on the other side of the blue box", fps=fps,
        cameras={"front": cam}, robot=robot, actions=spec.encode(T_world_ee, grip), action_spec=spec,
        object_names={1: "red_cube", 2: "blue_box"}, provenance=Provenance(source="r2rdreamer.io.synthetic", seed=seed),
    )


def _pick_place(start: np.ndarray, goal: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """EE positions ``(n, 4, 4)``, gripper ``(n,)`` and box poses ``(n, 4, 4)`` of a pick-and-place."""
    lift = np.array([0.0, 0.0, 0.12])
    keys = np.array([start + lift, start, start, start + lift, goal + lift, goal, goal, goal + lift])
    key_t = np.linspace(0.0, 1.0, len(keys))
    s = np.linspace(0.0, 1.0, n)
    pos = np.stack([np.interp(s, key_t, keys[:, i]) for i in range(3)], axis=1)
    closed = (s >= key_t[2]) & (s < key_t[6])
    grip = closed.astype(np.float64)
    box = np.where(closed[:, None], pos, np.where((s < key_t[2])[:, None], start, goal))
    T_ee = np.tile(np.eye(4), (n, 1, 1))
    T_ee[:, :3, 3] = pos
    T_box = np.tile(np.eye(4), (n, 1, 1))
    T_box[:, :3, 3] = box
    return T_ee, grip, T_box
