"""SE(3) validation and pose encodings.

Transforms are ``float64 (*, 4, 4)`` homogeneous matrices named by direction:
``T_a_b`` maps coordinates in frame ``b`` into frame ``a``.
Quaternions are scalar-last ``(x, y, z, w)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from r2rdreamer.core.errors import InputError

ORTHONORMAL_TOL = 1e-4  # float32 storage of a rotation keeps errors ~1e-7; 1e-4 flags real mistakes


def check_transforms(T: np.ndarray, field: str, tol: float = ORTHONORMAL_TOL) -> np.ndarray:
    """Validate rigid transforms and return them as float64.

    Args:
        T: ``(*, 4, 4)`` candidate transforms.
        field: name used in the error message.
        tol: max deviation of ``R^T R`` from identity and of ``det R`` from 1.

    Returns:
        ``(*, 4, 4)`` float64 copy of ``T``.

    Raises:
        InputError: on wrong shape, non-finite entries, a bottom row other than
            ``[0, 0, 0, 1]``, or a rotation block that is not orthonormal with det +1.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise InputError(f"expected (..., 4, 4) transforms, got shape {T.shape}", field)
    if not np.isfinite(T).all():
        raise InputError("transform has non-finite entries", field)
    bottom = T[..., 3, :]
    if np.abs(bottom - np.array([0.0, 0.0, 0.0, 1.0])).max(initial=0.0) > tol:
        raise InputError("transform bottom row is not [0, 0, 0, 1]", field)
    R = T[..., :3, :3]
    gram_err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    det_err = np.abs(np.linalg.det(R) - 1.0)
    bad = (gram_err > tol) | (det_err > tol)
    if bad.any():
        first = int(np.flatnonzero(bad.reshape(-1))[0])
        where = f"{field}[{first}]" if T.ndim > 2 else field
        raise InputError(
            f"rotation is not orthonormal with det +1 (|R^T R - I| = {gram_err.reshape(-1)[first]:.2e})",
            where,
        )
    return T


def check_intrinsics(K: np.ndarray, field: str) -> np.ndarray:
    """Validate a pinhole intrinsic matrix ``K (3, 3)`` and return it as float64.

    Raises:
        InputError: on wrong shape, non-finite entries, non-positive focal lengths or a
            last row other than ``[0, 0, 1]``.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise InputError(f"intrinsics K must have shape (3, 3), got {K.shape}", field)
    if not np.isfinite(K).all():
        raise InputError("intrinsics K has non-finite entries", field)
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}", field)
    if np.abs(K[2] - np.array([0.0, 0.0, 1.0])).max() > 1e-9:
        raise InputError("intrinsics K last row must be [0, 0, 1]", field)
    return K


def matrix_from_pos_quat(pos: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Build ``(*, 4, 4)`` transforms from positions ``(*, 3)`` and quaternions ``(*, 4)`` (xyzw).

    Quaternions are normalised first, so float32-stored values give exact rotations.
    """
    pos = np.asarray(pos, dtype=np.float64)
    quat = np.asarray(quat_xyzw, dtype=np.float64)
    batch = pos.shape[:-1]
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = Rotation.from_quat(quat.reshape(-1, 4)).as_matrix().reshape(batch + (3, 3))
    T[..., :3, 3] = pos
    T[..., 3, 3] = 1.0
    return T


def pos_quat_from_matrix(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split ``(*, 4, 4)`` transforms into positions ``(*, 3)`` and quaternions ``(*, 4)`` (xyzw, w >= 0)."""
    T = np.asarray(T, dtype=np.float64)
    batch = T.shape[:-2]
    quat = Rotation.from_matrix(T[..., :3, :3].reshape(-1, 3, 3)).as_quat(canonical=True)
    return T[..., :3, 3].copy(), quat.reshape(batch + (4,))


def invert(T_a_b: np.ndarray) -> np.ndarray:
    """``T_b_a (*, 4, 4)`` from rigid ``T_a_b (*, 4, 4)`` (transpose-based, no general inverse)."""
    T = np.asarray(T_a_b, dtype=np.float64)
    R_t = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = R_t
    out[..., :3, 3] = -(R_t @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def interpolate(T_a: np.ndarray, T_b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses ``(N, 4, 4)`` between ``T_a`` and ``T_b`` at fractions ``s (N,)`` in [0, 1]:
    linear in translation, slerp in rotation."""
    s = np.atleast_1d(np.asarray(s, dtype=np.float64))
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_a[:3, :3], T_b[:3, :3]])))
    out = np.tile(np.eye(4), (len(s), 1, 1))
    out[:, :3, :3] = slerp(s).as_matrix()
    out[:, :3, 3] = (1.0 - s)[:, None] * T_a[:3, 3] + s[:, None] * T_b[:3, 3]
    return out


def rot6d_from_matrix(R: np.ndarray) -> np.ndarray:
    """``(*, 6)``: the first two columns of rotations ``(*, 3, 3)``, column after column."""
    R = np.asarray(R, dtype=np.float64)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def matrix_from_rot6d(r6: np.ndarray) -> np.ndarray:
    """Rotations ``(*, 3, 3)`` from ``(*, 6)`` by Gram-Schmidt (inverse of ``rot6d_from_matrix``)."""
    r6 = np.asarray(r6, dtype=np.float64)
    a1, a2 = r6[..., :3], r6[..., 3:]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - (b1 * a2).sum(axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    return np.stack([b1, b2, np.cross(b1, b2)], axis=-1)
