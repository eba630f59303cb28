"""Variation beyond object placement: the robot's start configuration and the camera viewpoint."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from r2rdreamer.geometry.camera import TargetCamera


def look_at_point(T_world_cam: np.ndarray, plane_z: float) -> np.ndarray:
    """``(3,)`` where the camera's optical axis (OpenCV +z) meets the plane ``z = plane_z``; the
    point 1 m ahead when the axis never reaches it."""
    eye, axis = T_world_cam[:3, 3], T_world_cam[:3, 2]
    if axis[2] > -1e-6:
        return eye + axis
    return eye + axis * ((plane_z - eye[2]) / axis[2])


def perturb_camera(camera: TargetCamera, azimuth: float, elevation: float, offset: np.ndarray,
                   plane_z: float) -> TargetCamera:
    """The camera turned about its look-at point on the table by ``azimuth`` (about world z)
    and ``elevation`` (about the horizontal axis across the view), then moved by ``offset
    (3,)`` metres; intrinsics and image size unchanged."""
    T = np.asarray(camera.T_world_cam, dtype=np.float64)
    if azimuth == 0.0 and elevation == 0.0 and not np.any(offset):
        return camera
    pivot = look_at_point(T, plane_z)
    view = pivot - T[:3, 3]
    across = np.cross(view, [0.0, 0.0, 1.0])
    across = across / max(np.linalg.norm(across), 1e-12)
    R = Rotation.from_rotvec([0.0, 0.0, azimuth]).as_matrix() @ Rotation.from_rotvec(elevation * across).as_matrix()
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = pivot - R @ pivot + np.asarray(offset, dtype=np.float64)
    return TargetCamera(np.asarray(camera.K), M @ T, tuple(camera.size))


def start_configuration(q_source: np.ndarray, offset: np.ndarray, q_low: np.ndarray, q_high: np.ndarray) -> np.ndarray:
    """The source's first joint positions moved by ``offset (J,)`` rad, inside the limits."""
    return np.clip(np.asarray(q_source, dtype=np.float64) + offset, q_low, q_high)
