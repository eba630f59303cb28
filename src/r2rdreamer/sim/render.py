"""RGB, metric depth and object label masks from the world's fixed cameras."""

from __future__ import annotations

import mujoco
import numpy as np

from r2rdreamer.sim.world import World


class CameraRenderer:
    """Renders one camera of a ``World`` at ``(width, height)``; shadows and reflections off.

    One ``mujoco.Renderer`` (one GL context) serves colour, depth and segmentation passes.
    """

    def __init__(self, world: World, camera: str, width: int, height: int, geom_labels: np.ndarray) -> None:
        self.world, self.camera = world, camera
        self.renderer = mujoco.Renderer(world.model, height, width)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 1, 1, 0, 1, 1]  # group 3 = robot collision meshes, hidden
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        # label per segmentation id + 1 (id -1 = background)
        self.geom_labels = np.concatenate([[0], geom_labels]).astype(np.uint16)

    def render(self, with_depth: bool = True, with_masks: bool = True):
        """Returns rgb ``uint8 (H, W, 3)``, depth ``float32 (H, W)`` metres along the optical axis
        (0 = no surface), labels ``uint16 (H, W)`` (or None for the skipped outputs)."""
        r = self.renderer
        r.update_scene(self.world.data, self.camera, self.option)
        rgb = r.render().copy()
        depth = labels = None
        if with_depth:
            r.enable_depth_rendering()
            depth = r.render().astype(np.float32)
            r.disable_depth_rendering()
            depth[~np.isfinite(depth) | (depth > 10.0)] = 0.0
        if with_masks:
            r.enable_segmentation_rendering()
            seg = r.render()
            r.disable_segmentation_rendering()
            # compare with an int: comparing an array with the enum object goes element by element
            ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
            labels = self.geom_labels[ids + 1]
        return rgb, depth, labels

    def close(self) -> None:
        self.renderer.close()
