"""The tabletop world: table, lights, cameras and the Panda, built with ``mujoco.MjSpec``.

World frame = robot base frame (``panda_link0``), z up; the table top is the plane z = 0.
Task objects are added by a task (``tasks/``); free objects get a free joint, fixtures are
mocap bodies, so every object's initial pose can be set at reset without recompiling.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from r2rdreamer.core.errors import InputError
from r2rdreamer.geometry.camera import intrinsics_from_fovy, look_at
from r2rdreamer.robot.descriptions import (
    PANDA_ARM_JOINTS,
    PANDA_EE_LINK,
    PANDA_FINGER_JOINTS,
    panda_urdf,
)

TABLE_HALF = (0.55, 0.65, 0.03)  # metres
TABLE_CENTRE_X = 0.4  # the table spans x in [-0.15, 0.95]; the arm stands on it at the origin
HOME_Q = np.array([0.0, -0.6, 0.0, -2.4, 0.0, 1.8, 0.785])  # EE ~0.42 m in front, 0.35 m up
ARM_KP, ARM_KV = 3000.0, 150.0
FINGER_KP, FINGER_FORCE = 1500.0, 40.0


@dataclass(frozen=True)
class CameraSpec:
    """A fixed pinhole camera: OpenCV pose ``T_world_cam (4, 4)`` and vertical field of view."""

    name: str
    T_world_cam: np.ndarray
    fovy_deg: float = 43.6  # fx = fy ~ 600 px at 640x480

    @classmethod
    def looking_at(cls, name: str, eye, target, fovy_deg: float = 43.6) -> "CameraSpec":
        return cls(name, look_at(np.asarray(eye, float), np.asarray(target, float)), fovy_deg)

    @classmethod
    def from_calibration(cls, name: str, K: np.ndarray, T_world_cam: np.ndarray, size: tuple[int, int]) -> "CameraSpec":
        """The simulator camera matching a calibration (square pixels, centred principal point)."""
        w, h = size
        fovy = float(np.rad2deg(2.0 * np.arctan(0.5 * h / K[1, 1])))
        if not np.allclose(K, intrinsics_from_fovy(fovy, w, h), atol=1e-3):
            raise InputError("the simulator renders square pixels with a centred principal point; this K differs",
                             f"cameras.{name}.K")
        return cls(name, np.asarray(T_world_cam, float), fovy)

    def K(self, width: int, height: int) -> np.ndarray:
        return intrinsics_from_fovy(self.fovy_deg, width, height)


DEFAULT_CAMERAS = (
    CameraSpec.looking_at("front", (1.45, 0.0, 0.95), (0.35, 0.0, 0.12)),
    CameraSpec.looking_at("side", (0.45, -1.15, 0.8), (0.4, 0.0, 0.12)),
)
# other rig placements a user may have (``sim record --cameras high`` / ``low``): a high
# oblique view from behind the table's corner and a low one barely above the table
EXTRA_CAMERAS = (
    CameraSpec.looking_at("high", (1.05, 0.75, 1.45), (0.4, 0.0, 0.1)),
    CameraSpec.looking_at("low", (1.3, -0.35, 0.32), (0.4, 0.0, 0.1)),
)
CAMERAS = DEFAULT_CAMERAS + EXTRA_CAMERAS  # every camera ``sim record --cameras`` knows


@dataclass
class World:
    """A compiled world plus the indices the controller and renderer need."""

    model: mujoco.MjModel
    data: mujoco.MjData
    cameras: dict[str, CameraSpec]
    arm_qpos: np.ndarray  # (7,) qpos addresses of the arm joints
    arm_dof: np.ndarray  # (7,) dof addresses
    finger_qpos: np.ndarray  # (2,)
    arm_act: np.ndarray  # (7,) actuator ids
    finger_act: np.ndarray  # (2,)
    ee_body: int
    robot_bodies: set[int] = field(default_factory=set)

    def T_world_ee(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[self.ee_body].reshape(3, 3)
        T[:3, 3] = self.data.xpos[self.ee_body]
        return T


def robot_spec() -> mujoco.MjSpec:
    """The Panda from the shared URDF, with visual meshes non-colliding and position servos."""
    spec = mujoco.MjSpec.from_file(str(panda_urdf()))
    spec.option.timestep = 0.002
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    for geom in spec.geoms:
        if geom.meshname and spec.mesh(geom.meshname).file.endswith(".obj"):
            geom.contype, geom.conaffinity, geom.group = 0, 0, 2
        else:
            geom.group = 3  # collision meshes: not rendered
            geom.friction = [1.5, 0.01, 0.001]
    for body in spec.bodies:
        if body.name.startswith("panda_"):
            body.gravcomp = 1.0
    for name in PANDA_ARM_JOINTS:
        act = spec.add_actuator(name=f"act_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=ARM_KP, kv=ARM_KV)
        spec.joint(name).armature = 0.1
        spec.joint(name).damping = [5.0, 0.0, 0.0]
    for name in PANDA_FINGER_JOINTS:
        act = spec.add_actuator(name=f"act_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=FINGER_KP, kv=20.0)
        act.forcelimited = True
        act.forcerange = [-FINGER_FORCE, FINGER_FORCE]
        spec.joint(name).armature = 0.05
    return spec


def add_environment(spec: mujoco.MjSpec, cameras: tuple[CameraSpec, ...]) -> None:
    """Floor, table, lights and the fixed cameras (MuJoCo cameras look along -z, y up)."""
    wb = spec.worldbody
    # No multisampling: the segmentation pass's colour ids and depth stay exact at object edges
    # (MSAA would blend neighbouring ids), and software rendering is twice as fast.
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    wb.add_light(pos=[0.4, 0.0, 2.0], dir=[0, 0, -1], diffuse=[0.5, 0.5, 0.5], castshadow=False)
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], pos=[0, 0, -0.75],
                rgba=[0.35, 0.36, 0.38, 1])
    spec.add_texture(name="table_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.66, 0.54, 0.41], rgb2=[0.58, 0.47, 0.35], width=256, height=256)
    table_mat = spec.add_material(name="table_mat", texrepeat=[8, 8])
    table_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table_tex"
    wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_HALF), material="table_mat",
                pos=[TABLE_CENTRE_X, 0, -TABLE_HALF[2]], friction=[1.0, 0.01, 0.001], conaffinity=3)  # 2: cloth
    for cam in cameras:
        T = cam.T_world_cam
        R_mj = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # OpenCV -> MuJoCo camera axes
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R_mj.reshape(-1))
        wb.add_camera(name=cam.name, pos=list(T[:3, 3]), quat=list(quat), fovy=cam.fovy_deg)


def compile_world(spec: mujoco.MjSpec, cameras: tuple[CameraSpec, ...]) -> World:
    model = spec.compile()
    data = mujoco.MjData(model)

    def jnt(name: str) -> int:
        return model.joint(name).id

    arm = [jnt(n) for n in PANDA_ARM_JOINTS]
    fingers = [jnt(n) for n in PANDA_FINGER_JOINTS]
    robot_bodies = {i for i in range(model.nbody) if model.body(i).name.startswith("panda_")}
    return World(
        model=model, data=data, cameras={c.name: c for c in cameras},
        arm_qpos=np.array([model.jnt_qposadr[j] for j in arm]), arm_dof=np.array([model.jnt_dofadr[j] for j in arm]),
        finger_qpos=np.array([model.jnt_qposadr[j] for j in fingers]),
        arm_act=np.array([model.actuator(f"act_{n}").id for n in PANDA_ARM_JOINTS]),
        finger_act=np.array([model.actuator(f"act_{n}").id for n in PANDA_FINGER_JOINTS]),
        ee_body=model.body(PANDA_EE_LINK).id, robot_bodies=robot_bodies,
    )
