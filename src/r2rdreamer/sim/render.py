"""RGB, metric depth and object label masks from the world's fixed cameras.

Two render passes per frame through MuJoCo's low-level API: a colour pass, and a segmentation
pass whose colour buffer gives object ids and whose depth buffer gives metric depth (the same
conversion ``mujoco.Renderer`` applies, reverse-Z). On a software GL each pass costs a fixed
read-back, so this is a third faster than ``mujoco.Renderer``'s three passes; a test checks
that both produce the same pixels.
"""

from __future__ import annotations

import mujoco
import numpy as np

from r2rdreamer.sim.world import World

MAX_SCENE_GEOMS = 10_000


def _gl_context(width: int, height: int):
    """An offscreen GL context whose lifetime this module manages (its own ``__del__`` would free
    it behind our back, and an ``MjrContext`` freed in another current context corrupts that one)."""
    owned = type("OwnedGLContext", (mujoco.GLContext,), {"__del__": lambda self: None})
    return owned(width, height)


class CameraRenderer:
    """Renders one camera of a ``World`` at ``(width, height)``; shadows and reflections off.

    Args:
        geom_labels: ``(ngeom,)`` task-object label of each geom (0 = not a task object).
        flex_labels: ``(nflex,)`` label of each flex (cloth), or None.
    """

    def __init__(self, world: World, camera: str, width: int, height: int, geom_labels: np.ndarray,
                 flex_labels: np.ndarray | None = None) -> None:
        model = world.model
        self.world, self.width, self.height = world, width, height
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.gl = _gl_context(width, height)
        self.gl.make_current()
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reverse-Z read-back, as mujoco.Renderer
        self.scene = mujoco.MjvScene(model, MAX_SCENE_GEOMS)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = model.camera(camera).id
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 1, 1, 0, 1, 1]  # group 3 = robot collision meshes, hidden
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.labels_by_type = {int(mujoco.mjtObj.mjOBJ_GEOM): np.asarray(geom_labels, np.uint16),
                               int(mujoco.mjtObj.mjOBJ_FLEX): np.asarray(
                                   flex_labels if flex_labels is not None else [], np.uint16)}
        # metric depth from the reverse-Z depth buffer (float32 constants, as glFrustum)
        extent = model.stat.extent
        znear, zfar = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
        c = -(zfar + znear) / (zfar - znear)
        d = -(np.float32(2) * zfar * znear) / (zfar - znear)
        self._c, self._d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._seg = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)

    def render(self, with_depth: bool = True, with_masks: bool = True):
        """Returns rgb ``uint8 (H, W, 3)``, depth ``float32 (H, W)`` metres along the optical axis
        (0 = no surface), labels ``uint16 (H, W)`` (or None for the skipped outputs)."""
        model, data, flags = self.world.model, self.world.data, self.scene.flags
        self.gl.make_current()
        mujoco.mjv_updateScene(model, data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_readPixels(self._rgb, None, self.rect, self.context)
        rgb = np.flipud(self._rgb).copy()
        if not (with_depth or with_masks):
            return rgb, None, None
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(self.rect, self.scene, self.context)
            mujoco.mjr_readPixels(self._seg, self._depth if with_depth else None, self.rect, self.context)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        depth = self._metric_depth(np.flipud(self._depth)) if with_depth else None
        labels = self._labels(np.flipud(self._seg)) if with_masks else None
        return rgb, depth, labels

    def _metric_depth(self, z: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            depth = (self._d / (z.astype(np.float64) + self._c)).astype(np.float32)
        depth[~np.isfinite(depth) | (depth <= 0) | (depth > 10.0)] = 0.0
        return depth

    def _labels(self, seg: np.ndarray) -> np.ndarray:
        seg = seg.astype(np.int64)
        segimage = seg[..., 0] + seg[..., 1] * 256 + seg[..., 2] * 65536  # segid + 1; 0 = background
        lut = np.zeros(self.scene.ngeom + 2, np.uint16)
        for g in self.scene.geoms[: self.scene.ngeom]:
            table = self.labels_by_type.get(int(g.objtype))
            if g.segid >= 0 and table is not None and 0 <= g.objid < len(table):
                lut[g.segid + 1] = table[g.objid]
        return lut[np.clip(segimage, 0, len(lut) - 1)]

    def close(self) -> None:
        """Free the MuJoCo render context inside its own GL context, then the GL context."""
        if self.context is None:
            return
        self.gl.make_current()
        self.context.free()
        self.context = None
        self.gl.free()

    def __del__(self) -> None:
        if getattr(self, "context", None) is not None:
            try:
                self.close()
            except Exception:  # at interpreter exit EGL may already be torn down
                pass
