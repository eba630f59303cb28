"""RGB, metric depth and object label masks from the world's fixed cameras."""

from __future__ import annotations

import mujoco
import numpy as np

from r2rdreamer.sim.world import World


class CameraRenderer:
    """Renders one camera of a ``World`` at ``(width, height)``; shadows and reflections off."""

    def __init__(self, world: World, camera: str, width: int, height: int, geom_labels: np.ndarray) -> None:
        self.world, self.camera = world, camera
        self.rgb = mujoco.Renderer(world.model, height, width)
        self.depth = mujoco.Renderer(world.model, height, width)
        self.depth.enable_depth_rendering()
        self.seg = mujoco.Renderer(world.model, height, width)
        self.seg.enable_segmentation_rendering()
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 1, 1, 0, 1, 1]  # group 3 = robot collision meshes, hidden
        for r in (self.rgb, self.depth, self.seg):
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.geom_labels = geom_labels  # (ngeom,) uint16: task-object label per geom, 0 = none

    def render(self, with_depth: bool = True, with_masks: bool = True):
        """Returns rgb ``uint8 (H, W, 3)``, depth ``float32 (H, W)`` m (or None), labels ``uint16`` (or None)."""
        d = self.world.data
        self.rgb.update_scene(d, self.camera, self.option)
        rgb = self.rgb.render().copy()
        depth = labels = None
        if with_depth:
            self.depth.update_scene(d, self.camera, self.option)
            depth = self.depth.render().astype(np.float32)
            depth[~np.isfinite(depth) | (depth > 10.0)] = 0.0
        if with_masks:
            self.seg.update_scene(d, self.camera, self.option)
            seg = self.seg.render()
            ids, types = seg[..., 0], seg[..., 1]
            is_geom = (types == mujoco.mjtObj.mjOBJ_GEOM) & (ids >= 0)
            labels = np.zeros(ids.shape, np.uint16)
            labels[is_geom] = self.geom_labels[ids[is_geom]]
        return rgb, depth, labels

    def close(self) -> None:
        for r in (self.rgb, self.depth, self.seg):
            r.close()
