"""``build_bridge``: two white boxes set at a spacing, then a black plank across them.

The two white boxes look alike (``Task.look_alikes``), so nothing here depends on which is
``white_box_a``: the expert moves the one at the smaller world y to the -y side of the other,
and the stage and success checks accept either box beside the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.sim.expert import Waypoint, pick_and_place, top_down, wrap_yaw
from r2rdreamer.sim.tasks.base import Geom, Region, SimObject, SimState, Task, yaw_of

WHITE = (0.92, 0.92, 0.9, 1.0)
PILLAR_HALF = (0.02, 0.02, 0.03)
PLANK_HALF = (0.075, 0.02, 0.015)
SPACING = 0.11  # centre-to-centre distance of the two pillars (plank is 0.15 m long)
PILLAR_TOL = 0.03  # box a counts as placed within this distance of its spot (m): the plank still spans
TABLE = Region(x=(0.32, 0.66), y=(-0.3, 0.3))  # where the carried white box may be set down


def _objects() -> tuple[SimObject, ...]:
    # Each box has its own band of the table, as cover_object's and hang_cup's objects do: 30
    # workspace demos then leave a held-out configuration a median 7 cm from the nearest one,
    # as on those tasks (16 cm when every box could stand anywhere on the table;
    # benchmarks/demo_density.py). The white box at the smaller y is still the one carried.
    pillar = (Geom("box", PILLAR_HALF, rgba=WHITE),)
    yaw = (-0.5, 0.5)
    return (
        SimObject("white_box_a", 1, pillar, PILLAR_HALF[2], 0.03, Region((0.40, 0.46), (-0.24, -0.18), (-0.3, 0.3)),
                  Region((0.34, 0.56), (-0.30, -0.10), yaw), mass=0.05),
        SimObject("white_box_b", 2, pillar, PILLAR_HALF[2], 0.03, Region((0.52, 0.58), (-0.03, 0.03), (-0.3, 0.3)),
                  Region((0.44, 0.66), (-0.10, 0.10), yaw), mass=0.05),
        SimObject("black_box", 3, (Geom("box", PLANK_HALF, rgba=(0.08, 0.08, 0.08, 1.0)),), PLANK_HALF[2], 0.08,
                  Region((0.40, 0.46), (0.15, 0.21), (-0.3, 0.3)), Region((0.34, 0.56), (0.08, 0.30), yaw), mass=0.05),
    )


@dataclass
class BuildBridge(Task):
    name: str = "build_bridge"
    instruction: str = "place the two white boxes apart and put the black box across them"
    objects: tuple[SimObject, ...] = field(default_factory=_objects)
    # 2: the white boxes are named by position (the expert always carried white_box_a before);
    # 3: each box in its own band of the table (anywhere on it before)
    revision: int = 3

    def valid(self, poses: dict[str, np.ndarray]) -> bool:
        """The spot beside the white box at the larger y, where the other one goes, must be on
        the table and free."""
        poses = self.by_position(poses)
        target = _pillar_target(poses["white_box_b"])
        return TABLE.contains(target[:2, 3]) and all(
            np.linalg.norm(poses[n][:2, 3] - target[:2, 3]) > 0.09 for n in ("white_box_a", "black_box"))

    def expert(self, poses: dict[str, np.ndarray], T_world_ee_start: np.ndarray) -> list[Waypoint]:
        """Carry the white box at the smaller y to the other's -y side, then lay the plank across."""
        poses = self.by_position(poses)
        a, b, plank = poses["white_box_a"], poses["white_box_b"], poses["black_box"]
        a_target = _pillar_target(b)
        grasp_a = top_down(a[:3, 3], wrap_yaw(yaw_of(a), np.pi / 2))
        place_a = top_down(a_target[:3, 3], wrap_yaw(yaw_of(b), np.pi / 2))
        mid = 0.5 * (a_target[:3, 3] + b[:3, 3])
        mid[2] = 2 * PILLAR_HALF[2] + PLANK_HALF[2] + 0.006
        plank_yaw = wrap_yaw(yaw_of(b) + np.pi / 2)
        grasp_plank = top_down(plank[:3, 3], wrap_yaw(yaw_of(plank)))
        return pick_and_place(grasp_a, place_a) + pick_and_place(grasp_plank, top_down(mid, plank_yaw))

    def success(self, state: SimState) -> tuple[bool, str]:
        on_a = state.touching("black_box", "white_box_a")
        on_b = state.touching("black_box", "white_box_b")
        if state.touching("black_box", "table"):
            return False, "black box touches the table"
        if not (on_a and on_b):
            return False, "black box does not rest on both white boxes"
        for name in ("white_box_a", "white_box_b"):
            if not state.upright(name):
                return False, f"{name} toppled"
        return True, "bridge built"

    def stages(self, state: SimState) -> dict[str, bool]:
        a, b = state.pose("white_box_a"), state.pose("white_box_b")
        placed = any(np.linalg.norm(x[:2, 3] - _pillar_target(y)[:2, 3]) < PILLAR_TOL for x, y in ((a, b), (b, a)))
        upright = state.upright("white_box_a") and state.upright("white_box_b")
        on_both = state.touching("black_box", "white_box_a") and state.touching("black_box", "white_box_b")
        return {"a white box beside the other": bool(placed and upright),
                "black_box on both white boxes": bool(on_both and not state.touching("black_box", "table"))}


def _pillar_target(T_world_b: np.ndarray) -> np.ndarray:
    """Where the moved white box goes: SPACING along the other's (``T_world_b``) -y axis, same yaw."""
    T = T_world_b.copy()
    T[:3, 3] = T_world_b[:3, 3] - SPACING * T_world_b[:3, 1]
    return T
