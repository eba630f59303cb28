"""``pot_food``: put the onion in the pot, then move the pot onto the stove."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.sim.expert import Waypoint, pick_and_place, top_down, wrap_yaw
from r2rdreamer.sim.tasks.base import Geom, Region, SimObject, SimState, Task, yaw_of

ONION_R = 0.022
POT_R, POT_WALL_H, POT_BOTTOM = 0.062, 0.06, 0.01  # inner radius, wall height, bottom thickness (m)
HANDLE = (0.09, 0.0, 0.052)  # handle centre in the pot frame (origin at the bottom centre)
STOVE_HALF = (0.11, 0.11, 0.01)
SIDE = -np.pi / 2  # pots stand with the handle towards -y


def _pot_geoms() -> tuple[Geom, ...]:
    steel = (0.55, 0.57, 0.6, 1.0)
    geoms = [Geom("cylinder", (POT_R + 0.004, POT_BOTTOM / 2), (0, 0, POT_BOTTOM / 2), rgba=steel)]
    n = 16
    for k in range(n):
        a = 2 * np.pi * k / n
        r = POT_R + 0.002
        geoms.append(Geom("box", (0.004, r * np.tan(np.pi / n) + 0.001, POT_WALL_H / 2),
                          (r * np.cos(a), r * np.sin(a), POT_WALL_H / 2), (0.0, 0.0, a), steel))
    geoms.append(Geom("box", (0.026, 0.011, 0.008), HANDLE, rgba=(0.15, 0.15, 0.15, 1.0)))
    return tuple(geoms)


def _stove_geoms() -> tuple[Geom, ...]:
    return (Geom("box", STOVE_HALF, (0, 0, STOVE_HALF[2]), rgba=(0.2, 0.2, 0.22, 1.0)),
            Geom("cylinder", (0.07, 0.001), (0, 0, 2 * STOVE_HALF[2] + 0.001), rgba=(0.75, 0.2, 0.1, 1.0)))


def _objects() -> tuple[SimObject, ...]:
    # Each object has its own band of the table (onion at +y, pot in the middle, stove at -y),
    # as cover_object's and hang_cup's objects do: 30 workspace demos then leave a held-out
    # configuration a median 7 cm from the nearest one, as on those tasks (14 cm when every
    # object could stand anywhere on the 32 x 60 cm table; benchmarks/demo_density.py).
    return (
        SimObject("onion", 1, (Geom("sphere", (ONION_R,), rgba=(0.6, 0.35, 0.5, 1.0)),), ONION_R, 0.03,
                  Region((0.40, 0.46), (0.14, 0.20)), Region((0.34, 0.58), (0.06, 0.30)), mass=0.03, friction=1.5),
        SimObject("pot", 2, _pot_geoms(), 0.0, 0.1, Region((0.48, 0.54), (-0.02, 0.04), (SIDE - 0.3, SIDE + 0.3)),
                  Region((0.40, 0.64), (-0.10, 0.12), (SIDE - 0.5, SIDE + 0.5)), mass=0.1, torsional_friction=0.05),
        SimObject("stove", 3, _stove_geoms(), 0.0, 0.16, Region((0.40, 0.46), (-0.26, -0.21), (-0.3, 0.3)),
                  Region((0.34, 0.54), (-0.30, -0.14), (-0.5, 0.5)), fixture=True),
    )


@dataclass
class PotFood(Task):
    name: str = "pot_food"
    instruction: str = "put the onion in the pot, then put the pot on the stove"
    objects: tuple[SimObject, ...] = field(default_factory=_objects)
    revision: int = 2  # 2: each object in its own band of the table (anywhere on it before)

    def expert(self, poses: dict[str, np.ndarray], T_world_ee_start: np.ndarray) -> list[Waypoint]:
        onion, pot, stove = poses["onion"], poses["pot"], poses["stove"]
        drop = pot[:3, 3] + np.array([0.0, 0.0, POT_BOTTOM + ONION_R + 0.035])
        yaw = wrap_yaw(yaw_of(pot), np.pi / 2)
        skill_1 = pick_and_place(top_down(onion[:3, 3], yaw), top_down(drop, yaw))
        handle = pot @ np.r_[HANDLE, 1.0]
        pot_target = stove.copy()
        pot_target[:3, :3] = pot[:3, :3]
        pot_target[2, 3] = stove[2, 3] + 2 * STOVE_HALF[2] + 0.004
        handle_target = pot_target @ np.r_[HANDLE, 1.0]
        grip_yaw = wrap_yaw(yaw_of(pot))
        skill_2 = pick_and_place(top_down(handle[:3], grip_yaw), top_down(handle_target[:3], grip_yaw))
        return skill_1 + skill_2

    def success(self, state: SimState) -> tuple[bool, str]:
        if not _pot_on_stove(state):
            return False, "pot is not on the stove"
        if state.touching("pot", "table"):
            return False, "pot touches the table"
        if not _onion_in_pot(state):
            return False, "onion is not in the pot"
        return True, "onion in the pot, pot on the stove"

    def stages(self, state: SimState) -> dict[str, bool]:
        return {"onion in the pot": _onion_in_pot(state), "pot on the stove": _pot_on_stove(state)}


def _pot_on_stove(state: SimState) -> bool:
    """The pot's origin lies over the stove plate and the two touch."""
    in_stove = np.linalg.inv(state.pose("stove")) @ state.pose("pot")[:, 3]
    return bool(abs(in_stove[0]) < STOVE_HALF[0] and abs(in_stove[1]) < STOVE_HALF[1]) and state.touching("pot", "stove")


def _onion_in_pot(state: SimState) -> bool:
    """The onion's centre is inside the pot's wall cylinder (pot frame)."""
    in_pot = np.linalg.inv(state.pose("pot")) @ state.pose("onion")[:, 3]
    return bool(np.hypot(in_pot[0], in_pot[1]) <= POT_R and 0.0 < in_pot[2] < POT_WALL_H)
