"""An object seen from closer than its source view: each point covers its source pixel's
footprint, so the object renders solid, and its outline does not grow over the background."""

import cv2
import numpy as np

from r2rdreamer.geometry.camera import intrinsics_from_fovy
from r2rdreamer.projection.render import (EditedObject, ProjectionConfig, RobotPoints, project_frame,
                                          render_environment)

W, H = 96, 72
K = intrinsics_from_fovy(50.0, W, H)


def _lifted_square(z: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """One point per source pixel of a square patch 2 m away (camera = world), and its footprints."""
    u, v = np.meshgrid(np.arange(40, 56), np.arange(28, 44))
    pts = np.column_stack([(u.ravel() - K[0, 2]) / K[0, 0] * z, (v.ravel() - K[1, 2]) / K[1, 1] * z,
                           np.full(u.size, z)])
    return pts, pts[:, 2] / K[0, 0]


def test_a_magnified_object_is_solid_and_its_outline_does_not_grow():
    pts, spacing = _lifted_square()
    closer = pts * [1, 1, 0.4]  # 2.5x magnified: points 2.5 px apart
    colors = np.full((len(pts), 3), 200, np.uint8)
    wall = np.column_stack([np.random.default_rng(0).uniform(-3, 3, (60000, 2)), np.full(60000, 3.0)])
    env = render_environment(wall, np.full((len(wall), 3), 50, np.uint8), K, np.eye(4), (W, H),
                             ProjectionConfig(splat_radius=1))
    empty = RobotPoints(np.zeros((0, 3)), np.zeros((0, 3), np.uint8))
    config = ProjectionConfig(occlusion=False)

    def shown(obj: EditedObject) -> np.ndarray:
        return project_frame({1: obj}, empty, env, K, np.eye(4), (W, H), config).label == 1

    dots = shown(EditedObject(closer, colors, closer))
    solid = shown(EditedObject(closer, colors, closer, spacing))
    # the outline: the pixels the points hit one each, closed (what the surface covers)
    outline = cv2.morphologyEx(dots.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)).astype(bool)
    inner = cv2.erode(outline.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert dots[inner].mean() < 0.3  # one pixel per point: mostly the wall shows through
    assert solid[inner].all()  # the footprints close it
    assert not (solid & ~outline).any()  # and nothing spills past the outline
    same = shown(EditedObject(pts, colors, pts, spacing))  # seen from where it was lifted
    np.testing.assert_array_equal(same, shown(EditedObject(pts, colors, pts)))
