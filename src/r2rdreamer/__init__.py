"""R2RDreamer: 3D-aware real-to-real augmentation of RGB-D robot demonstrations.

Conventions used throughout the package (see ``docs/architecture.md``):

* World frame = robot base frame; units are metres, seconds and radians.
* ``T_a_b`` is a 4x4 float64 transform mapping coordinates in frame ``b`` into frame ``a``.
* Cameras use OpenCV pinhole axes (x right, y down, z forward).
* RGB is ``uint8 (H, W, 3)``; depth is ``float32 (H, W)`` in metres, 0 = invalid;
  object masks are ``uint16 (H, W)`` label images, 0 = background.
* Gripper command in [0, 1]: 0 = open, 1 = closed.
"""

__version__ = "0.1.0"
