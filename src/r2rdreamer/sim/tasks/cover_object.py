"""``cover_object``: take the cloth off the rack and lay it over the black box."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.sim.cloth import ClothSpec
from r2rdreamer.sim.expert import Waypoint, above, top_down, wrap_yaw
from r2rdreamer.sim.tasks.base import Geom, Region, SimObject, SimState, Task, pose, yaw_of

BAR_Z, BAR_R = 0.2, 0.008
BOX_HALF = (0.04, 0.04, 0.03)
COVER_THRESHOLD = 0.8  # share of the box's top face that must lie under the cloth
CLOTH = ClothSpec("cloth")


def _rack_geoms() -> tuple[Geom, ...]:
    wood = (0.45, 0.3, 0.18, 1.0)
    return (Geom("box", (0.05, 0.16, 0.006), (0, 0, 0.006), rgba=wood),
            *(Geom("box", (0.01, 0.01, BAR_Z / 2), (0, s * 0.15, BAR_Z / 2), rgba=wood) for s in (-1, 1)),
            Geom("capsule", (BAR_R, 0.15), (0, 0, BAR_Z), (np.pi / 2, 0.0, 0.0), (0.7, 0.7, 0.72, 1.0)))


def _objects() -> tuple[SimObject, ...]:
    ws = Region(x=(0.34, 0.62), y=(-0.28, 0.28), yaw=(-0.3, 0.3))
    rack_source = Region((0.50, 0.55), (-0.20, -0.14), (-0.15, 0.15))
    return (
        SimObject("cloth", 1, (), 0.0, 0.0, rack_source, ws, cloth=CLOTH),
        SimObject("rack", 2, _rack_geoms(), 0.0, 0.17, rack_source, Region(ws.x, (-0.28, 0.0), (-0.2, 0.2)), fixture=True,
                  friction=0.05),
        SimObject("black_box", 3, (Geom("box", BOX_HALF, rgba=(0.06, 0.06, 0.06, 1.0)),), BOX_HALF[2], 0.06,
                  Region((0.42, 0.48), (0.12, 0.18), (-0.3, 0.3)), Region(ws.x, (0.0, 0.28), ws.yaw), mass=0.3),
    )


def cloth_on_rack(T_world_rack: np.ndarray) -> np.ndarray:
    """Where the flat cloth starts: centred just above the rack's bar (it then drapes over it)."""
    return T_world_rack @ pose(0.0, 0.0, BAR_Z + BAR_R + 0.012, 0.0)


@dataclass
class CoverObject(Task):
    name: str = "cover_object"
    instruction: str = "take the blue cloth off the rack and cover the black box with it"
    objects: tuple[SimObject, ...] = field(default_factory=_objects)
    settle_s: float = 1.5  # the cloth drapes over the bar

    def sample_poses(self, rng: np.random.Generator, placement: str = "source", tries: int = 1000) -> dict[str, np.ndarray]:
        """Rack and box as usual; the cloth always starts on the rack."""
        poses = super().sample_poses(rng, placement, tries)
        poses["cloth"] = cloth_on_rack(poses["rack"])
        return poses

    def _separated(self, poses: dict[str, np.ndarray]) -> bool:
        return super()._separated({k: v for k, v in poses.items() if k != "cloth"})

    def expert(self, poses: dict[str, np.ndarray], T_world_ee_start: np.ndarray) -> list[Waypoint]:
        rack, box = poses["rack"], poses["black_box"]
        yaw = wrap_yaw(yaw_of(rack) + np.pi / 2)  # fingers close across the bar
        fold = (rack @ np.r_[0.0, 0.0, BAR_Z + BAR_R + 0.016, 1.0])[:3]
        T_pinch = top_down(fold, yaw)
        T_lifted = above(T_pinch, 0.22)
        top = box[:3, 3] + np.array([0.0, 0.0, BOX_HALF[2]])
        T_over = top_down(top + np.array([0.0, 0.0, 0.2]), yaw)
        T_low = top_down(top + np.array([0.0, 0.0, 0.04]), yaw)
        return [
            Waypoint(above(T_pinch, 0.1), 0.0, 1.5),
            Waypoint(T_pinch, 0.0, 1.0),
            Waypoint(T_pinch, 1.0, 0.5),
            Waypoint(T_lifted, 1.0, 1.2),
            Waypoint(T_over, 1.0, 1.8),
            Waypoint(T_over, 1.0, 1.0),  # let the cloth stop swinging
            Waypoint(T_low, 1.0, 1.5),
            Waypoint(T_low, 0.0, 0.5),
            Waypoint(above(T_low, 0.1), 0.0, 0.8),
        ]

    def success(self, state: SimState) -> tuple[bool, str]:
        if not state.upright("black_box"):
            return False, "black box toppled"
        covered = cover_fraction(state.cloth_vertices("cloth"), state.pose("black_box"))
        if covered < COVER_THRESHOLD:
            return False, f"cloth covers {covered:.0%} of the box top (needs {COVER_THRESHOLD:.0%})"
        return True, f"cloth covers {covered:.0%} of the box top"

    def stages(self, state: SimState) -> dict[str, bool]:
        covered = cover_fraction(state.cloth_vertices("cloth"), state.pose("black_box"))
        return {"cloth reaches the box top": covered > 0.0,
                "cloth covers the box": covered >= COVER_THRESHOLD and state.upright("black_box")}


def cover_fraction(vertices: np.ndarray, T_world_box: np.ndarray, spacing: float = CLOTH.spacing) -> float:
    """Share of a 7x7 grid on the box's top face that has a cloth vertex above it within one
    cloth spacing (horizontally)."""
    s = np.linspace(-0.85, 0.85, 7)
    gx, gy = np.meshgrid(s * BOX_HALF[0], s * BOX_HALF[1])
    pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, BOX_HALF[2]), np.ones(gx.size)], 1) @ T_world_box.T
    above_top = vertices[vertices[:, 2] > pts[0, 2] - 0.005]
    if len(above_top) == 0:
        return 0.0
    d = np.linalg.norm(pts[:, None, :2] - above_top[None, :, :2], axis=2).min(axis=1)
    return float((d < spacing).mean())
