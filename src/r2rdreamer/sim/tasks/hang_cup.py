"""``hang_cup``: hang two mugs by their handles on two different hooks of a rack."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from r2rdreamer.sim.expert import Waypoint, above, carry, top_down, wrap_yaw
from r2rdreamer.sim.tasks.base import Geom, Region, SimObject, SimState, Task, yaw_of

CUP_R, CUP_H = 0.032, 0.075
HOLE = np.array([0.0, 0.048, 0.038])  # handle hole centre in the cup frame (bottom centre origin)
HOLE_HALF_Z = 0.02
GRASP = np.array([0.0, -CUP_R, CUP_H - 0.013])  # tcp on the rim opposite the handle
BAR_Z, PEG_LEN, PEG_R, PEG_TILT = 0.27, 0.1, 0.006, np.deg2rad(12)
PEG_Y = (-0.1, 0.0, 0.1)
TRANSIT_Z = 0.42  # tool centre point height when travelling between hooks and mugs
FIRST_PEG, SECOND_PEG = 0, 2  # the far hook first, so the second mug never passes the first


def _cup_geoms(rgba: tuple[float, float, float, float]) -> tuple[Geom, ...]:
    geoms = [Geom("cylinder", (CUP_R + 0.002, 0.004), (0, 0, 0.004), rgba=rgba)]
    n = 14
    for k in range(n):
        a = 2 * np.pi * k / n
        geoms.append(Geom("box", (0.003, CUP_R * np.tan(np.pi / n) + 0.001, CUP_H / 2),
                          (CUP_R * np.cos(a), CUP_R * np.sin(a), CUP_H / 2), (0.0, 0.0, a), rgba))
    geoms += [Geom("box", (0.004, 0.017, 0.004), (0, 0.052, 0.062), rgba=rgba),
              Geom("box", (0.004, 0.017, 0.004), (0, 0.052, 0.014), rgba=rgba),
              Geom("box", (0.004, 0.004, 0.026), (0, 0.065, 0.04), rgba=rgba)]
    return tuple(geoms)


def _peg(y: float) -> tuple[np.ndarray, np.ndarray]:
    """(tip, base) of a peg in the rack frame; pegs point to -x, tilted up by PEG_TILT."""
    base = np.array([-0.012, y, BAR_Z])
    tip = base + PEG_LEN * np.array([-np.cos(PEG_TILT), 0.0, np.sin(PEG_TILT)])
    return tip, base


def _rack_geoms() -> tuple[Geom, ...]:
    wood = (0.45, 0.3, 0.18, 1.0)
    geoms = [Geom("box", (0.06, 0.17, 0.006), (0, 0, 0.006), rgba=wood)]
    geoms += [Geom("box", (0.012, 0.012, BAR_Z / 2), (0, s * 0.16, BAR_Z / 2), rgba=wood) for s in (-1, 1)]
    geoms.append(Geom("box", (0.012, 0.172, 0.012), (0, 0, BAR_Z), rgba=wood))
    for y in PEG_Y:
        tip, base = _peg(y)
        geoms.append(Geom("capsule", (PEG_R, PEG_LEN / 2), tuple(0.5 * (tip + base)), (0.0, -(np.pi / 2 - PEG_TILT), 0.0),
                          (0.7, 0.7, 0.72, 1.0)))
    return tuple(geoms)


PEG_GEOMS = {f"rack_g{4 + i}": i for i in range(len(PEG_Y))}  # geom index after plate, 2 posts, bar


def _objects() -> tuple[SimObject, ...]:
    ws = Region(x=(0.34, 0.56), y=(-0.05, 0.3), yaw=(-0.3, 0.3))
    return (
        SimObject("cup_a", 1, _cup_geoms((0.85, 0.3, 0.25, 1.0)), 0.0, 0.075, Region((0.38, 0.43), (0.10, 0.15), (-0.3, 0.3)),
                  ws, mass=0.08, torsional_friction=0.05),
        SimObject("cup_b", 2, _cup_geoms((0.25, 0.55, 0.8, 1.0)), 0.0, 0.075, Region((0.46, 0.51), (0.20, 0.25), (-0.3, 0.3)),
                  ws, mass=0.08, torsional_friction=0.05),
        SimObject("rack", 3, _rack_geoms(), 0.0, 0.18, Region((0.60, 0.63), (-0.14, -0.09), (-0.15, 0.15)),
                  Region((0.56, 0.66), (-0.2, 0.0), (-0.25, 0.25)), fixture=True),
    )


@dataclass
class HangCup(Task):
    name: str = "hang_cup"
    instruction: str = "hang the red mug and the blue mug on two different hooks of the rack"
    objects: tuple[SimObject, ...] = field(default_factory=_objects)

    def valid(self, poses: dict[str, np.ndarray]) -> bool:
        """Cups stand clear of the space in front of the rack the arm passes through."""
        rack_inv = np.linalg.inv(poses["rack"])
        for cup in ("cup_a", "cup_b"):
            p = rack_inv @ poses[cup][:, 3]
            if p[0] > -0.16 and -0.25 < p[1] < 0.2:
                return False
        return True

    def expert(self, poses: dict[str, np.ndarray], T_world_ee_start: np.ndarray) -> list[Waypoint]:
        return self._hang(poses["cup_a"], poses["rack"], FIRST_PEG) + self._hang(poses["cup_b"], poses["rack"], SECOND_PEG)

    def _hang(self, cup: np.ndarray, rack: np.ndarray, peg: int) -> list[Waypoint]:
        grasp_pos = (cup @ np.r_[GRASP, 1.0])[:3]
        T_grasp = top_down(grasp_pos, wrap_yaw(yaw_of(cup)))
        tip, base = (rack @ np.r_[p, 1.0] for p in _peg(PEG_Y[peg]))
        axis = (base - tip)[:3] / np.linalg.norm((base - tip)[:3])

        def cup_at(hole_world: np.ndarray) -> np.ndarray:
            T = np.eye(4)
            T[:3, :3] = rack[:3, :3]
            T[:3, 3] = hole_world - rack[:3, :3] @ HOLE
            return T

        front = tip[:3] - 0.05 * axis
        on_peg = tip[:3] + 0.05 * axis
        hung = on_peg - np.array([0.0, 0.0, HOLE_HALF_Z - PEG_R - 0.004])
        ee = [carry(T_grasp, cup, cup_at(p)) for p in (front, on_peg, hung)]
        lift_off = cup.copy()
        lift_off[2, 3] += 0.2
        T_lifted = carry(T_grasp, cup, lift_off)
        T_front_high = carry(T_grasp, cup, above(cup_at(front), 0.04))
        released = above(ee[2], 0.07)
        backed_off = released.copy()
        backed_off[:3, 3] -= 0.14 * axis  # out past the peg tip before travelling on
        raised = backed_off.copy()
        raised[2, 3] = max(raised[2, 3], TRANSIT_Z)  # above the hooks' tips
        return [
            Waypoint(above(T_grasp, TRANSIT_Z - T_grasp[2, 3]), 0.0, 1.5),
            Waypoint(above(T_grasp, 0.06), 0.0, 1.0),
            Waypoint(T_grasp, 0.0, 1.0),
            Waypoint(T_grasp, 1.0, 0.6),
            Waypoint(T_lifted, 1.0, 1.0),
            Waypoint(T_front_high, 1.0, 1.8),
            Waypoint(ee[0], 1.0, 0.8),
            Waypoint(ee[1], 1.0, 1.2),
            Waypoint(ee[2], 1.0, 0.6),
            Waypoint(ee[2], 0.0, 0.5),
            Waypoint(released, 0.0, 0.8),
            Waypoint(backed_off, 0.0, 1.0),
            Waypoint(raised, 0.0, 0.6),
        ]

    def success(self, state: SimState) -> tuple[bool, str]:
        pegs = []
        for cup in ("cup_a", "cup_b"):
            if state.touching(cup, "table"):
                return False, f"{cup} touches the table"
            peg = _hook_of(state, cup)
            if peg is None:
                return False, f"{cup} does not hang from a hook"
            pegs.append(peg)
        if pegs[0] == pegs[1]:
            return False, "both cups hang from the same hook"
        return True, "both cups hang from different hooks"

    def stages(self, state: SimState) -> dict[str, bool]:
        return {f"{cup} on a hook": _hook_of(state, cup) is not None for cup in ("cup_a", "cup_b")}


def _hook_of(state: SimState, cup: str) -> int | None:
    """The hook a cup hangs from: off the table and touching exactly one peg; else None."""
    if state.touching(cup, "table"):
        return None
    touched = {PEG_GEOMS[g] for g in state.touched_geoms(cup, "rack") if g in PEG_GEOMS}
    return touched.pop() if len(touched) == 1 else None


