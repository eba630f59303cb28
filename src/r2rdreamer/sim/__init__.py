"""Simulated tabletop testbed (MuJoCo): records source demos like a real recorder and judges
augmented ones by replaying their actions. A *user* of the library: the pipeline never imports it.
"""

import os

# Offscreen rendering without a display; EGL (Mesa llvmpipe) is present on CPU machines.
os.environ.setdefault("MUJOCO_GL", "egl")
