"""Deformable cloth (MuJoCo flex) and the pinch model the gripper uses on it.

A cloth is a ``flexcomp`` grid whose vertices are small bodies with three slide joints. Its
pose ``T_world_cloth`` places the flat rest grid (centred on the cloth, in its x-y plane);
the cloth then drapes over whatever lies beneath while the scene settles.

Parallel-jaw friction on a two-dimensional flex is not reliable in MuJoCo (and the arm does
not collide with the cloth), so closing the gripper pinches: every vertex within
``PINCH_RADIUS`` of the tool centre point is tied by a point constraint to a mocap "picker"
that follows the hand, until the gripper opens; the rest of the cloth hangs from those
vertices. A command whose tool centre point misses the cloth grasps nothing, so the judge still
checks where the gripper goes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from r2rdreamer.core.actions import gripper_closed

PINCH_RADIUS = 0.045  # metres
CLOTH_CONTACT_BIT = 2  # geoms whose conaffinity has this bit collide with cloth; the arm's do not


@dataclass(frozen=True)
class ClothSpec:
    name: str
    count: tuple[int, int] = (9, 9)
    spacing: float = 0.028
    mass: float = 0.04
    rgba: tuple[float, float, float, float] = (0.15, 0.35, 0.85, 1.0)
    radius: float = 0.004

    def rest_grid(self) -> np.ndarray:
        """``(N, 3)`` vertex positions of the flat cloth in its own frame (centred, z = 0)."""
        nx, ny = self.count
        xs = (np.arange(nx) - (nx - 1) / 2) * self.spacing
        ys = (np.arange(ny) - (ny - 1) / 2) * self.spacing
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)


def add_cloth(spec: mujoco.MjSpec, cloth: ClothSpec) -> None:
    """Attach the cloth's flexcomp at the world origin (the pinch, not the fingers, holds it)."""
    nx, ny = cloth.count
    rgba = " ".join(map(str, cloth.rgba))
    xml = f"""<mujoco><worldbody>
      <flexcomp name="{cloth.name}" type="grid" count="{nx} {ny} 1" spacing="{cloth.spacing} {cloth.spacing} 0.01"
                radius="{cloth.radius}" rgba="{rgba}" dim="2" mass="{cloth.mass}">
        <edge equality="true" damping="0.02"/>
        <contact condim="3" solref="0.01 1" selfcollide="none" friction="0.5" contype="2" conaffinity="2"/>
      </flexcomp>
    </worldbody></mujoco>"""
    child = mujoco.MjSpec.from_string(xml)
    spec.worldbody.add_frame().attach_body(child.worldbody, f"{cloth.name}_", "")
    picker = spec.worldbody.add_body(name=f"{cloth.name}_picker", mocap=True)
    picker.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.002, 0, 0], contype=0, conaffinity=0,
                    rgba=[0, 0, 0, 0])
    for i in range(cloth.count[0] * cloth.count[1]):  # switched on by the pinch
        spec.add_equality(name=f"{cloth.name}_pinch{i}", type=mujoco.mjtEq.mjEQ_CONNECT, name1=f"{cloth.name}_picker",
                          name2=f"{cloth.name}_{cloth.name}_{i}", objtype=mujoco.mjtObj.mjOBJ_BODY, active=False)


class ClothHandle:
    """Runtime access to one compiled cloth: placing it, its vertices, and pinching."""

    def __init__(self, model: mujoco.MjModel, cloth: ClothSpec, hand_body: int) -> None:
        self.spec, self.model, self.hand = cloth, model, hand_body
        self.flex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, f"{cloth.name}_{cloth.name}")
        n = cloth.count[0] * cloth.count[1]
        self.bodies = np.array([model.body(f"{cloth.name}_{cloth.name}_{i}").id for i in range(n)])
        self.qpos = np.array([model.jnt_qposadr[model.body_jntadr[b]] for b in self.bodies])
        self.body_pos0 = model.body_pos[self.bodies].copy()
        self.rest = cloth.rest_grid()
        self.picker = model.body_mocapid[model.body(f"{cloth.name}_picker").id]
        self.eqs = np.array([model.equality(f"{cloth.name}_pinch{i}").id for i in range(n)])
        self._release()

    def _release(self, data: mujoco.MjData | None = None) -> None:
        if data is not None:
            data.eq_active[self.eqs] = 0
        self.closed = False
        self.held = np.zeros(0, int)  # pinched vertex indices

    def place(self, data: mujoco.MjData, T_world_cloth: np.ndarray) -> None:
        """Put the flat rest grid at ``T_world_cloth`` (before ``mj_forward``)."""
        target = self.rest @ T_world_cloth[:3, :3].T + T_world_cloth[:3, 3]
        for k in range(3):
            data.qpos[self.qpos + k] = target[:, k] - self.body_pos0[:, k]
        self._release(data)

    def vertices(self, data: mujoco.MjData) -> np.ndarray:
        """``(N, 3)`` world positions of the cloth's vertices."""
        return data.xpos[self.bodies].copy()

    def update_pinch(self, data: mujoco.MjData, gripper: float) -> None:
        """On a closing command pinch the vertices near the tool centre point; on open, release."""
        closing = bool(gripper_closed(gripper))
        if closing and not self.closed:
            tcp, R = data.xpos[self.hand], data.xmat[self.hand].reshape(3, 3)
            verts = self.vertices(data)
            self.held = np.flatnonzero(np.linalg.norm(verts - tcp, axis=1) < PINCH_RADIUS)
            self._follow(data)
            for v in self.held:
                self.model.eq_data[self.eqs[v], :3] = R.T @ (verts[v] - tcp)  # in the picker (hand) frame
                self.model.eq_data[self.eqs[v], 3:6] = 0.0  # the vertex body's origin
                data.eq_active[self.eqs[v]] = 1
        elif not closing:
            data.eq_active[self.eqs] = 0
            self.held = np.zeros(0, int)
        self.closed = closing

    def _follow(self, data: mujoco.MjData) -> None:
        data.mocap_pos[self.picker] = data.xpos[self.hand]
        mujoco.mju_mat2Quat(data.mocap_quat[self.picker], data.xmat[self.hand])

    def hold(self, data: mujoco.MjData) -> None:
        """Keep the picker on the hand (call after every physics step)."""
        if len(self.held):
            self._follow(data)
