"""A robot from its URDF: forward / inverse kinematics (pinocchio) and surface samples
(yourdfpy + trimesh) re-posed by FK, so the arm can be rebuilt as a point set in any frame.

Frames: every pose is expressed in the robot base frame (= the world frame of an episode);
``T_base_link`` maps link coordinates into the base frame. Units: metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from r2rdreamer.core.errors import InputError

if TYPE_CHECKING:
    from r2rdreamer.core.episode import RobotDescription

_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


@dataclass(frozen=True)
class IKResult:
    """An IK answer. ``success`` is False when no restart met the tolerances: ``q`` is then the
    closest configuration found, never to be used as if it reached the target."""

    q: np.ndarray  # (J,)
    success: bool
    pos_err: float  # metres
    rot_err: float  # radians
    restarts: int


@dataclass(frozen=True)
class SurfaceSamples:
    """Points sampled once on the visual meshes, each in its link's frame."""

    points: np.ndarray  # (N, 3) link frame
    normals: np.ndarray  # (N, 3) unit outward face normals, link frame
    colors: np.ndarray  # (N, 3) uint8, the mesh material colour
    link: np.ndarray  # (N,) index into RobotModel.sampled_links


@dataclass(frozen=True)
class PosedSurface:
    """The surface samples posed by FK, in the robot base frame (= world frame)."""

    points: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3) unit
    colors: np.ndarray  # (N, 3) uint8 material colours
    link: np.ndarray  # (N,)


class RobotModel:
    """Kinematics and appearance of a URDF robot.

    Args:
        urdf: the URDF file (meshes resolved relative to it).
        base_link, ee_link: the base frame and the end-effector frame (a link or frame name).
        joint_names: the joints an episode's ``joint_positions`` columns hold, in order.
        gripper_joints: joint -> (open, closed) position for joints driven by the gripper
            command in [0, 1]; by default every prismatic joint not in ``joint_names``, open at
            its upper limit and closed at its lower limit.
        num_samples: surface points over the whole robot, spread by mesh area.
    """

    def __init__(self, urdf: str | Path, base_link: str, ee_link: str, joint_names: tuple[str, ...] | list[str],
                 gripper_joints: dict[str, tuple[float, float]] | None = None, num_samples: int = 20_000,
                 seed: int = 0) -> None:
        import pinocchio as pin

        self.urdf = Path(urdf)
        self.settings = {"base_link": base_link, "ee_link": ee_link, "joint_names": tuple(joint_names),
                         "gripper_joints": gripper_joints, "num_samples": num_samples, "seed": seed}
        if not self.urdf.is_file():
            raise InputError("robot URDF not found", str(self.urdf))
        try:
            self.model = pin.buildModelFromUrdf(str(self.urdf))
        except (ValueError, RuntimeError) as err:  # what pinocchio raises for a bad URDF
            raise InputError(f"cannot load URDF: {err}", str(self.urdf)) from None
        self.data = self.model.createData()
        self.base_frame = self._frame(base_link)
        self.ee_frame = self._frame(ee_link)
        self.joint_names = tuple(joint_names)
        self.q_index, self.v_index = self._joint_indices(self.joint_names)
        self.q_low = self.model.lowerPositionLimit[self.q_index]
        self.q_high = self.model.upperPositionLimit[self.q_index]
        self.gripper = self._gripper_joints(gripper_joints)
        self.samples, self.sampled_links, area = _sample_surfaces(self.urdf, num_samples, seed)
        self.sample_spacing = float(np.sqrt(area / len(self.samples.points)))  # m, mean gap between samples
        self.link_frames = [self._frame(name) for name in self.sampled_links]

    def __reduce__(self):
        """Pickled as its URDF path and settings (rebuilt identically in another process)."""
        return (_rebuild, (str(self.urdf), self.settings))

    # ---------------------------------------------------------------- setup
    def _frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise InputError(f"no link or frame named {name!r} in the URDF", str(self.urdf))
        return self.model.getFrameId(name)

    def _joint_indices(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        q_idx, v_idx = [], []
        for name in names:
            if not self.model.existJointName(name):
                raise InputError(f"no joint named {name!r} in the URDF", str(self.urdf))
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq != 1:
                raise InputError(f"joint {name!r} is not a 1-DoF joint", str(self.urdf))
            q_idx.append(joint.idx_q)
            v_idx.append(joint.idx_v)
        return np.array(q_idx), np.array(v_idx)

    def _gripper_joints(self, given: dict[str, tuple[float, float]] | None) -> list[tuple[int, float, float]]:
        if given is None:
            given = {}
            for jid in range(1, self.model.njoints):
                name = self.model.names[jid]
                joint = self.model.joints[jid]
                if name not in self.joint_names and joint.shortname() in _PRISMATIC:
                    given[name] = (self.model.upperPositionLimit[joint.idx_q], self.model.lowerPositionLimit[joint.idx_q])
        return [(self.model.joints[self.model.getJointId(n)].idx_q, float(o), float(c)) for n, (o, c) in given.items()]

    # ------------------------------------------------------------ kinematics
    def full_q(self, q: np.ndarray, gripper: float = 0.0) -> np.ndarray:
        """The URDF's configuration vector from joint positions ``(J,)`` and a gripper command."""
        import pinocchio as pin

        full = pin.neutral(self.model)
        full[self.q_index] = q
        for idx, open_q, closed_q in self.gripper:
            full[idx] = open_q + float(np.clip(gripper, 0.0, 1.0)) * (closed_q - open_q)
        return full

    def _forward(self, q: np.ndarray, gripper: float = 0.0) -> None:
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, self.full_q(q, gripper))

    def _T_base(self, frame: int) -> np.ndarray:
        T_world_base = self.data.oMf[self.base_frame].homogeneous
        return np.linalg.solve(T_world_base, self.data.oMf[frame].homogeneous)

    def T_base_ee(self, q: np.ndarray) -> np.ndarray:
        """``(4, 4)`` end-effector pose for joint positions ``q (J,)``."""
        self._forward(np.asarray(q, dtype=np.float64))
        return self._T_base(self.ee_frame)

    def link_poses(self, q: np.ndarray, gripper: float = 0.0) -> np.ndarray:
        """``(L, 4, 4)`` ``T_base_link`` of every sampled link (order of ``sampled_links``)."""
        self._forward(np.asarray(q, dtype=np.float64), gripper)
        return np.stack([self._T_base(f) for f in self.link_frames])

    def ik(self, T_base_ee: np.ndarray, q_init: np.ndarray, rng: np.random.Generator | None = None,
           restarts: int = 20, pos_tol: float = 1e-3, rot_tol: float = 1e-2, iters: int = 100) -> IKResult:
        """Joint positions reaching ``T_base_ee`` (damped least squares, joint limits, restarts
        from random configurations drawn from ``rng``)."""
        rng = rng or np.random.default_rng(0)
        best = None
        q0 = np.clip(np.asarray(q_init, dtype=np.float64), self.q_low, self.q_high)
        for attempt in range(restarts + 1):
            start = q0 if attempt == 0 else rng.uniform(self.q_low, self.q_high)
            q, pe, re = self._dls(np.asarray(T_base_ee, dtype=np.float64), start, iters, pos_tol, rot_tol)
            if best is None or pe + 0.1 * re < best[1] + 0.1 * best[2]:
                best = (q, pe, re)
            if pe < pos_tol and re < rot_tol:
                return IKResult(q, True, pe, re, attempt)
        return IKResult(best[0], False, best[1], best[2], restarts)

    def _dls(self, target: np.ndarray, q: np.ndarray, iters: int, pos_tol: float, rot_tol: float,
             damping: float = 1e-4) -> tuple[np.ndarray, float, float]:
        import pinocchio as pin

        T_world_base = None
        for _ in range(iters):
            full = self.full_q(q)
            pin.framesForwardKinematics(self.model, self.data, full)
            if T_world_base is None:
                T_world_base = self.data.oMf[self.base_frame].homogeneous
            T_world_target = T_world_base @ target
            current = self.data.oMf[self.ee_frame]
            pos_err = T_world_target[:3, 3] - current.translation
            rot_err = pin.log3(T_world_target[:3, :3] @ current.rotation.T)
            pe, re = float(np.linalg.norm(pos_err)), float(np.linalg.norm(rot_err))
            if pe < 0.1 * pos_tol and re < 0.1 * rot_tol:
                break
            J = pin.computeFrameJacobian(self.model, self.data, full, self.ee_frame, pin.LOCAL_WORLD_ALIGNED)
            J = J[:, self.v_index]
            err = np.concatenate([pos_err, rot_err])
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
            q = np.clip(q + dq * min(1.0, 0.3 / max(np.abs(dq).max(), 1e-12)), self.q_low, self.q_high)
        return q, pe, re

    # ------------------------------------------------------------ appearance
    @property
    def finger_samples(self) -> np.ndarray:
        """``bool (N,)``: the surface samples on links the gripper command moves (the fingers).

        A gripper command is not a finger position: a closed command on a held object leaves
        the real fingers at the object's width while the model closes them fully, over it."""
        if not hasattr(self, "_finger_samples"):
            q = 0.5 * (self.q_low + self.q_high)
            moved = np.abs(self.link_poses(q, 0.0) - self.link_poses(q, 1.0)).reshape(len(self.link_frames), -1)
            self._finger_samples = np.isin(self.samples.link, np.nonzero(moved.max(axis=1) > 1e-9)[0])
        return self._finger_samples

    def surface_points(self, q: np.ndarray, gripper: float = 0.0) -> PosedSurface:
        """The surface samples posed for joint positions ``q (J,)`` and gripper command."""
        T = self.link_poses(q, gripper)
        s = self.samples
        R, t = T[s.link, :3, :3], T[s.link, :3, 3]
        points = np.einsum("nij,nj->ni", R, s.points) + t
        normals = np.einsum("nij,nj->ni", R, s.normals)
        return PosedSurface(points, normals, s.colors, s.link)


def _rebuild(urdf: str, settings: dict) -> RobotModel:
    return RobotModel(urdf, **settings)


def _sample_surfaces(urdf: Path, num_samples: int, seed: int) -> tuple[SurfaceSamples, list[str], float]:
    """Area-weighted samples on every link's visual meshes (link frame, material colours), the
    link names, and the meshes' total area (m^2)."""
    import trimesh
    import yourdfpy

    robot = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=False)
    meshes, links, colors = [], [], []
    for link in robot.robot.links:
        for visual in link.visuals:
            geom = visual.geometry
            if geom.mesh is None:
                continue
            path = Path(geom.mesh.filename)
            path = path if path.is_absolute() else urdf.parent / path
            mesh = trimesh.load(path, force="mesh")
            if geom.mesh.scale is not None:
                mesh.apply_scale(geom.mesh.scale)
            if visual.origin is not None:
                mesh.apply_transform(visual.origin)
            rgba = visual.material.color.rgba if visual.material is not None and visual.material.color is not None else (0.7, 0.7, 0.7, 1.0)
            meshes.append(mesh)
            links.append(link.name)
            colors.append(np.asarray(rgba[:3]) * 255)
    if not meshes:
        raise InputError("the URDF has no visual meshes to sample", str(urdf))
    names = sorted(set(links), key=links.index)
    areas = np.array([m.area for m in meshes])
    counts = np.maximum(1, np.round(num_samples * areas / areas.sum()).astype(int))
    rng_seed = np.random.default_rng(seed)
    pts, nrm, cols, idx = [], [], [], []
    for mesh, link, color, n in zip(meshes, links, colors, counts):
        p, face = trimesh.sample.sample_surface(mesh, int(n), seed=int(rng_seed.integers(2**31)))
        pts.append(p)
        nrm.append(mesh.face_normals[face])
        cols.append(np.tile(color, (len(p), 1)))
        idx.append(np.full(len(p), names.index(link)))
    samples = SurfaceSamples(np.concatenate(pts), np.concatenate(nrm), np.concatenate(cols).astype(np.uint8), np.concatenate(idx))
    return samples, names, float(areas.sum())


def robot_model(description: "RobotDescription", urdf: str | Path | None = None, **kwargs) -> RobotModel:
    """The model of an episode's arm from its ``RobotDescription`` (see ``resolve_urdf``)."""
    from r2rdreamer.robot.descriptions import resolve_urdf

    if not description.base_link or not description.ee_link or not description.joint_names:
        raise InputError("robot description needs base_link, ee_link and joint_names", "robot")
    path = resolve_urdf(description.name, description.urdf, urdf)
    return RobotModel(path, description.base_link, description.ee_link, description.joint_names, **kwargs)
