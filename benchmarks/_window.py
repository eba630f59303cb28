"""The image window that shows a task's workspace: where a policy's ``image_crop`` goes.

The window is the pixel box around the projection of the workspace volume (every object's
workspace region in world x and y, from the table up to ``z_top`` metres) in a simulator camera
at a given image size, widened by ``margin`` pixels and clipped to the image. Pixels outside it
show the floor, the robot's base and the room, which no task decision needs.

It holds the movable objects' regions only, not a task's fixed parts: checked on the 32
held-out configurations at 128x128 with ``z_top`` 0.15, every object centre of build_bridge,
pot_food and hang_cup lies inside, and 90% of cover_object's (its cloth starts up to 0.22 m
high); whether hang_cup's hooks are inside was not checked.
"""

from __future__ import annotations

import itertools

import numpy as np

from r2rdreamer.geometry.camera import project, transform_points
from r2rdreamer.geometry.se3 import invert


def camera_named(name: str):
    """The simulator camera ``name`` (a ``CameraSpec`` that ``sim record --cameras`` knows)."""
    from r2rdreamer.sim.world import CAMERAS

    return next(c for c in CAMERAS if c.name == name)


def front_camera():
    """The simulator's ``front`` camera (``CameraSpec``), the one the protocol's policies see."""
    return camera_named("front")


def encoder_resize(images: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(N, H, W, C)`` images resized to ``size`` (width, height) as the policy's encoder does
    under ``image_resize`` (bilinear, antialiased), float32 in the input's units."""
    import torch

    x = torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32)).permute(0, 3, 1, 2)
    y = torch.nn.functional.interpolate(x, size=(size[1], size[0]), mode="bilinear", antialias=True)
    return y.permute(0, 2, 3, 1).numpy()


def workspace_window(task, camera, size: tuple[int, int], z_top: float = 0.2,
                     margin: int = 2) -> list[int]:
    """``[top, left, height, width]`` in pixels of a ``size`` (width, height) image of the
    simulator ``camera`` (a ``CameraSpec``) that holds the workspace volume of ``task``."""
    w, h = size
    xs = [v for o in task.objects for v in o.workspace.x]
    ys = [v for o in task.objects for v in o.workspace.y]
    corners = np.array(list(itertools.product((min(xs), max(xs)), (min(ys), max(ys)), (0.0, z_top))))
    uv = project(camera.K(w, h), transform_points(invert(camera.T_world_cam), corners))
    left, top = np.floor(uv.min(0)).astype(int) - margin
    right, bottom = np.ceil(uv.max(0)).astype(int) + margin
    left, top = max(0, int(left)), max(0, int(top))
    right, bottom = min(w, int(right)), min(h, int(bottom))
    return [top, left, bottom - top, right - left]


def with_window(settings: dict, task_name: str, size: str) -> dict:
    """A ``policy_presets.py`` variant's settings with its ``window`` (the z top, metres) turned
    into the ``image_crop`` that holds ``task_name``'s workspace in the front camera at ``size``
    (``WxH``); settings without one come back unchanged (a copy)."""
    settings = dict(settings)
    z_top = settings.pop("window", None)
    if z_top is None:
        return settings
    from r2rdreamer.sim.tasks import make_task

    wh = tuple(int(v) for v in size.lower().split("x"))
    return {**settings, "image_crop": workspace_window(make_task(task_name), front_camera(), wh, z_top)}
