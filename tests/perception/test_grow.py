"""Region growing (``perception.grow``) on a synthetic frame: an object grows over pixels of
its colour that are continuous in depth, and an object marked ``known_only`` (one in the
gripper) never grows into the objects' footprints, where the background is not known."""

import numpy as np

from r2rdreamer.perception.grow import grow


def _frame():
    """A 20x20 flat table at 1 m, grey; an object (id 1) labelled on columns 8..11; columns
    12..15 show the same colour and depth but lie in the anchor frame's footprint (unknown)."""
    h, w = 20, 20
    depth = np.ones((h, w), np.float32)
    rgb = np.full((h, w, 3), 120, np.uint8)
    labels = np.zeros((h, w), np.uint16)
    labels[:, 8:12] = 1
    known = np.ones((h, w), bool)
    known[:, 12:16] = False
    return labels, depth, rgb, known


def test_an_object_grows_over_its_colour_where_depth_is_continuous():
    labels, depth, rgb, known = _frame()
    out = grow(labels.copy(), {1: np.full((4, 3), 120)}, depth, rgb, np.ones_like(known), known, steps=3)
    assert (out[:, 12:15] == 1).all() and (out[:, 5:8] == 1).all()
    depth[:, 4:8] = 0.9  # a 10 cm step: not the same surface
    out = grow(labels.copy(), {1: np.full((4, 3), 120)}, depth, rgb, np.ones_like(known), known, steps=3)
    assert not (out[:, 4:8] == 1).any()


def test_a_known_only_object_does_not_take_a_footprint():
    labels, depth, rgb, known = _frame()
    out = grow(labels.copy(), {1: np.full((4, 3), 120)}, depth, rgb, np.ones_like(known), known, steps=3,
               known_only=frozenset({1}))
    assert not (out[:, 12:16] == 1).any()
    assert (out[:, 5:8] == 1).all()  # it still grows where the background is known
