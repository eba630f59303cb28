"""Pure numpy geometry: SE(3) transforms, rotations, camera checks. No I/O."""

from r2rdreamer.geometry.se3 import (
    check_intrinsics,
    check_transforms,
    matrix_from_pos_quat,
    pos_quat_from_matrix,
)

__all__ = ["check_intrinsics", "check_transforms", "matrix_from_pos_quat", "pos_quat_from_matrix"]
