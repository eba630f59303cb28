"""``TabletopEnv``: one task's world, reset to given object poses, stepped by EE-pose commands."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.sim.cloth import CLOTH_CONTACT_BIT, ClothHandle, add_cloth
from r2rdreamer.sim.control import Controller, IKResult
from r2rdreamer.sim.render import CameraRenderer
from r2rdreamer.sim.tasks.base import SimObject, SimState, Task
from r2rdreamer.sim.world import DEFAULT_CAMERAS, HOME_Q, CameraSpec, add_environment, compile_world, robot_spec

_GEOM_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
               "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}


def _add_object(spec: mujoco.MjSpec, obj: SimObject) -> None:
    body = spec.worldbody.add_body(name=obj.name, pos=[0, 0, obj.resting_z], mocap=obj.fixture)
    if not obj.fixture:
        body.add_freejoint(name=f"{obj.name}_free")
    mass_each = obj.mass / len(obj.geoms)
    for i, g in enumerate(obj.geoms):
        quat = Rotation.from_euler("xyz", g.euler).as_quat(scalar_first=True)
        size = list(g.size) + [0.0] * (3 - len(g.size))
        geom = body.add_geom(name=f"{obj.name}_g{i}", type=_GEOM_TYPES[g.type], size=size, pos=list(g.pos),
                             quat=list(quat), rgba=list(g.rgba), friction=[obj.friction, obj.torsional_friction, 0.001],
                             condim=4, solref=[0.01, 1.0], conaffinity=1 | CLOTH_CONTACT_BIT)
        if not obj.fixture:
            geom.mass = mass_each


class TabletopEnv:
    """A task's MuJoCo world with the Panda, controlled at ``task.fps``.

    Args:
        size: ``(width, height)`` of rendered frames, or None for a simulator that never renders
            (replay without ``--render``).
    """

    def __init__(self, task: Task, cameras: tuple[CameraSpec, ...] = DEFAULT_CAMERAS,
                 size: tuple[int, int] | None = None) -> None:
        self.task = task
        spec = robot_spec()
        add_environment(spec, cameras)
        for obj in task.objects:
            if obj.cloth is not None:
                add_cloth(spec, obj.cloth)
            else:
                _add_object(spec, obj)
        self.world = compile_world(spec, cameras)
        m = self.world.model
        self.cloths = {o.name: ClothHandle(m, o.cloth, self.world.ee_body) for o in task.objects if o.cloth}
        self.body = {o.name: m.body(o.name).id for o in task.objects if o.cloth is None}
        self.body["table"] = int(m.geom("table").bodyid[0])
        self.label_of_body = {self.body[o.name]: o.label for o in task.objects if o.cloth is None}
        geom_labels = np.array([self.label_of_body.get(int(b), 0) for b in m.geom_bodyid], np.uint16)
        flex_labels = np.zeros(m.nflex, np.uint16)
        for o in task.objects:
            if o.cloth is not None:
                flex_labels[self.cloths[o.name].flex_id] = o.label
        self.controller = Controller(self.world, task.fps)
        self.size = size
        self.renderers = {c.name: CameraRenderer(self.world, c.name, size[0], size[1], geom_labels, flex_labels)
                          for c in cameras} if size else {}

    # ----------------------------------------------------------------- state
    def reset(self, poses: dict[str, np.ndarray], q_start: np.ndarray = HOME_Q) -> None:
        """Robot at ``q_start`` with the gripper open, objects at ``poses`` (``T_world_obj``)."""
        w = self.world
        mujoco.mj_resetData(w.model, w.data)
        w.data.qpos[w.arm_qpos] = q_start
        w.data.qpos[w.finger_qpos] = 0.04
        w.data.ctrl[w.arm_act] = q_start
        w.data.ctrl[w.finger_act] = 0.04
        for obj in self.task.objects:
            T = np.asarray(poses[obj.name], dtype=np.float64)
            if obj.cloth is not None:
                self.cloths[obj.name].place(w.data, T)
                continue
            quat = Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)
            if obj.fixture:
                mocap = w.model.body_mocapid[self.body[obj.name]]
                w.data.mocap_pos[mocap], w.data.mocap_quat[mocap] = T[:3, 3], quat
            else:
                adr = w.model.jnt_qposadr[w.model.body_jntadr[self.body[obj.name]]]
                w.data.qpos[adr:adr + 3], w.data.qpos[adr + 3:adr + 7] = T[:3, 3], quat
        mujoco.mj_forward(w.model, w.data)
        for _ in range(int(self.task.settle_s / w.model.opt.timestep)):
            mujoco.mj_step(w.model, w.data)

    def step(self, T_world_ee: np.ndarray, gripper: float) -> IKResult:
        if not self.cloths:
            return self.controller.step(T_world_ee, gripper)
        for cloth in self.cloths.values():
            cloth.update_pinch(self.world.data, gripper)
        return self.controller.step(T_world_ee, gripper, self._hold_cloths)

    def _hold_cloths(self, data: mujoco.MjData) -> None:
        for cloth in self.cloths.values():
            cloth.hold(data)

    def joint_positions(self) -> np.ndarray:
        return self.world.data.qpos[self.world.arm_qpos].copy()

    def T_world_ee(self) -> np.ndarray:
        return self.world.T_world_ee()

    def object_pose(self, name: str) -> np.ndarray:
        """``T_world_obj``; for a cloth, its vertex centroid with the world's orientation."""
        if name in self.cloths:
            T = np.eye(4)
            T[:3, 3] = self.cloths[name].vertices(self.world.data).mean(axis=0)
            return T
        d, b = self.world.data, self.body[name]
        T = np.eye(4)
        T[:3, :3] = d.xmat[b].reshape(3, 3)
        T[:3, 3] = d.xpos[b]
        return T

    def object_poses(self) -> dict[str, np.ndarray]:
        return {o.name: self.object_pose(o.name) for o in self.task.objects}

    def in_contact(self, a: str, b: str) -> bool:
        d, m = self.world.data, self.world.model
        ba, bb = int(self.body[a]), int(self.body[b])
        for c in d.contact[: d.ncon]:
            pair = {int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])}
            if pair == {ba, bb} or (ba == bb and len(pair) == 1):
                return True
        return False

    def contact_geoms(self, a: str, b: str) -> set[str]:
        """Names of ``b``'s geoms in contact with any geom of ``a``."""
        d, m = self.world.data, self.world.model
        ba, bb = int(self.body[a]), int(self.body[b])
        out = set()
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            if (b1, b2) == (ba, bb):
                out.add(m.geom(g2).name)
            elif (b2, b1) == (ba, bb):
                out.add(m.geom(g1).name)
        return out

    def success(self) -> tuple[bool, str]:
        return self.task.success(SimState(self))

    def stages(self) -> dict[str, bool]:
        """The task's sub-goals that hold now (``Task.stages``)."""
        return self.task.stages(SimState(self))

    # ------------------------------------------------------------- rendering
    def observe(self, with_depth: bool = True, with_masks: bool = True) -> dict[str, tuple]:
        """Per camera: rgb ``uint8 (H, W, 3)``, depth ``float32 (H, W)`` metres, labels ``uint16 (H, W)``."""
        return {name: r.render(with_depth, with_masks) for name, r in self.renderers.items()}

    def close(self) -> None:
        for r in self.renderers.values():
            r.close()
