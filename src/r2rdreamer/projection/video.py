"""The masked control video of one edited episode, produced as a stream of frames.

Per source frame ``t`` an edit (``FrameEdit``) says where each task object goes (a world-frame
rigid transform applied to the points lifted at ``t``) and what the arm does (edited joint
positions). ``ControlVideo`` lifts the frame, applies the edit, rebuilds the arm from its
model, and projects everything into the target camera with the occlusion operators. The
static environment layer is rendered once per target camera, so a frame costs the objects
and the arm only. One frame is held at a time: memory does not grow with episode length.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

import cv2

from r2rdreamer.geometry.camera import TargetCamera, scaled_intrinsics, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.geometry.zbuffer import Splatted
from r2rdreamer.projection.occlusion import backside_proxy
from r2rdreamer.projection.render import (ENVIRONMENT, ControlFrame, EditedObject, ProjectionConfig, RobotPoints,
                                          project_frame, render_environment)
from r2rdreamer.scene.lift import PointSet
from r2rdreamer.scene.source import SourceFrame, SourceScene


@dataclass(frozen=True)
class FrameEdit:
    """The edit of one source frame.

    Attributes:
        t: the source frame.
        object_transforms: object id -> ``(4, 4)`` world-frame transform applied to that
            object's points lifted at ``t`` (``P^ = T P``); objects not listed stay put.
        joint_positions: ``(J,)`` the edited arm's joints; gripper: its command in [0, 1].
    """

    t: int
    joint_positions: np.ndarray
    gripper: float
    object_transforms: dict[int, np.ndarray] = field(default_factory=dict)


def identity_edits(source: SourceScene) -> Iterator[FrameEdit]:
    """The edit that changes nothing (the identity check of the whole stage)."""
    robot = source.episode.robot
    for t in range(source.num_frames):
        g = float(robot.gripper[t]) if robot.gripper is not None else 0.0
        yield FrameEdit(t, robot.joint_positions[t], g)


def add_far_background(layer: Splatted, far: np.ndarray, far_rgb: np.ndarray) -> Splatted:
    """The environment layer with background pixels that have no depth (``far (H, W)``,
    colours ``far_rgb (H, W, 3)``, resized to the layer's size when it differs) filled in where
    no point landed, at depth ``inf`` so every point in front wins them. Valid for the view
    those pixels were seen from only."""
    h, w = layer.hit.shape
    if far.shape != (h, w):
        far = cv2.resize(far.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
        far_rgb = cv2.resize(far_rgb, (w, h), interpolation=cv2.INTER_AREA)
    fill = far & ~layer.hit
    rgb, depth, label = layer.rgb.copy(), layer.depth.copy(), layer.label.copy()
    rgb[fill], depth[fill], label[fill] = far_rgb[fill], np.inf, ENVIRONMENT
    return Splatted(rgb, depth, label, layer.index, layer.score)


def facing(points: np.ndarray, normals: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """``bool (N,)``: surface samples whose outward normal faces the camera at ``eye (3,)`` (a
    closed surface's back-facing samples are always hidden behind its front)."""
    return np.einsum("ij,ij->i", np.asarray(points) - eye, np.asarray(normals)) < 0


class ControlVideo:
    """Stream the control frames of ``source`` under a sequence of ``FrameEdit``.

    Args:
        source: a prepared ``SourceScene``.
        camera: the target camera (default: the source camera at frame 0).
        config: the occlusion operators' parameters.
    """

    def __init__(self, source: SourceScene, camera: TargetCamera | None = None,
                 config: ProjectionConfig = ProjectionConfig()) -> None:
        if not source.prepared:
            source.prepare()
        self.source, self.config = source, config
        w, h = source.camera.image_size
        self.camera = camera or TargetCamera(source.K, source.T_world_cam(0), (w, h))
        self._environment: Splatted | None = None
        if source.background is not None:  # static: one layer for the whole video
            bg = source.background
            self._environment = render_environment(bg.points, bg.colors, self.camera.K, self.camera.T_world_cam,
                                                   self.camera.size, config)
            if self.is_source_camera:
                self._environment = add_far_background(self._environment, source.fused.far, source.fused.far_rgb)

    @property
    def background_layer(self) -> Splatted | None:
        """The static environment rendered once in the target camera (None: not fused)."""
        return self._environment

    @property
    def is_source_camera(self) -> bool:
        """True when the target camera sees what the source camera saw at frame 0, at its own
        resolution (the source view, possibly resized)."""
        cam, src = self.camera, self.source
        K = scaled_intrinsics(src.K, src.camera.image_size, cam.size)
        return np.allclose(cam.K, K) and np.allclose(cam.T_world_cam, src.T_world_cam(0))

    def environment(self, frame: SourceFrame | None) -> Splatted:
        """The environment layer of a frame: the fused background, or this frame's own."""
        if self._environment is not None:
            return self._environment
        env = frame.lifted.environment
        return render_environment(env.points, env.colors, self.camera.K, self.camera.T_world_cam,
                                  self.camera.size, self.config)

    def objects(self, t: int, lifted: dict[int, PointSet], edit: FrameEdit) -> dict[int, EditedObject]:
        """The objects lifted at source frame ``t`` with their backside proxies (built before
        the edit, along the source rays), moved by the edit's transforms. Each point's footprint
        is its source pixel's size (source depth / focal length): rendered from closer than the
        source saw it, a point covers the disc that pixel spans there instead of one pixel."""
        T_world_src = self.source.T_world_cam(t)
        eye, focal = T_world_src[:3, 3], float(self.source.K[0, 0])
        T_src_world = invert(T_world_src)
        out = {}
        for k, obj in lifted.items():
            proxy = backside_proxy(obj.points, eye, self.config.delta, self.config.camvis_radius, focal)
            spacing = transform_points(T_src_world, obj.points)[:, 2] / focal
            T = edit.object_transforms.get(k)
            if T is not None:
                out[k] = EditedObject(transform_points(T, obj.points), obj.colors, transform_points(T, proxy), spacing)
            else:
                out[k] = EditedObject(obj.points, obj.colors, proxy, spacing)
        return out

    def unmoved(self, edit: FrameEdit) -> bool:
        """True when the edit leaves the arm as the source had it at that frame."""
        q, gripper = self.source.arm_state(edit.t)
        return np.allclose(edit.joint_positions, q, atol=1e-9) and abs(edit.gripper - gripper) < 1e-9

    def robot(self, edit: FrameEdit, frame: SourceFrame | None) -> RobotPoints:
        """The edited arm as points. Where the edit leaves the arm as the source had it, the
        frame's own robot pixels (lifted; ``frame`` is then needed); a moved arm is the model's
        camera-facing samples, coloured from the source video by normal direction
        (``RobotAppearance``)."""
        if frame is not None and self.unmoved(edit):  # the arm as this frame's pixels show it
            pixels = frame.lifted.robot
            return RobotPoints(pixels.points, pixels.colors, np.ones(len(pixels), bool))
        surface = self.source.robot.surface_points(edit.joint_positions, edit.gripper)
        keep = facing(surface.points, surface.normals, self.camera.T_world_cam[:3, 3])
        index = np.flatnonzero(keep)
        colors = self.source.appearance.colors(surface.normals[index], index)
        return RobotPoints(surface.points[keep], colors, self.source.appearance.seen[keep],
                           self.source.robot.sample_spacing)

    def frame(self, edit: FrameEdit) -> ControlFrame:
        """The control frame of one edit. The source frame is lifted whole only when the edit
        needs more than its objects (an unmoved arm, no fused background)."""
        whole = self._environment is None or self.unmoved(edit)
        src = self.source.frame(edit.t) if whole else None
        lifted = src.lifted.objects if src is not None else self.source.objects(edit.t)
        cam = self.camera
        return project_frame(self.objects(edit.t, lifted, edit), self.robot(edit, src), self.environment(src), cam.K,
                             cam.T_world_cam, cam.size, self.config)

    def frames(self, edits: Iterable[FrameEdit]) -> Iterator[ControlFrame]:
        """Control frames in the order of ``edits``, one at a time."""
        for edit in edits:
            yield self.frame(edit)
