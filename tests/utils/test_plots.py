"""The PNG plots: each series is drawn in its own colour, where its points are."""

import cv2
import numpy as np

from r2rdreamer.utils.plots import success_plot


def test_success_plot_draws_every_series_at_its_rates(tmp_path):
    path = tmp_path / "s.png"
    success_plot({"demos": [(1, 0.0, 0.0, 0.1), (5, 0.5, 0.3, 0.7), (30, 1.0, 0.9, 1.0)],
                  "augmented": [(1, 0.25, 0.1, 0.4)]}, path, "t")
    img = cv2.imread(str(path))[..., ::-1]
    blue, red = np.all(img == (20, 80, 200), -1), np.all(img == (220, 30, 30), -1)
    assert blue.sum() > 50 and red.sum() > 20
    rows_blue, rows_red = np.nonzero(blue)[0], np.nonzero(red)[0]
    # rate 1.0 at the top of the frame, 0.25 in the lower half
    assert rows_blue.min() < 0.2 * img.shape[0] and 0.5 * img.shape[0] < np.median(rows_red) < 0.9 * img.shape[0]


def test_placement_map_puts_each_objects_placements_where_they_are_on_the_table(tmp_path):
    from r2rdreamer.utils.plots import placement_map

    def moved(dx, dy):
        T = np.eye(4)
        T[:2, 3] = dx, dy
        return T

    pivots = {"a": np.array([0.5, 0.2, 0.0]), "b": np.array([0.5, -0.2, 0.0])}  # a on the robot's left
    placements = [{"a": moved(dx, 0.0), "b": moved(dx, 0.0)} for dx in np.linspace(-0.05, 0.05, 11)]
    path = tmp_path / "map.png"
    placement_map(path, pivots, placements, (0.3, 0.7, -0.3, 0.3))
    img = cv2.imread(str(path))[..., ::-1]
    a, b = np.all(img == (20, 80, 200), -1), np.all(img == (220, 30, 30), -1)
    assert a.sum() > 30 and b.sum() > 30
    assert np.median(np.nonzero(a)[1]) < np.median(np.nonzero(b)[1])  # +y is drawn on the left
    again = tmp_path / "again.png"
    placement_map(again, pivots, placements, (0.3, 0.7, -0.3, 0.3))
    assert again.read_bytes() == path.read_bytes()  # no timestamp: the same bytes


def test_loss_plot_writes_a_png_for_any_length(tmp_path):
    from r2rdreamer.utils.plots import loss_plot

    for n in (0, 1, 3, 500):
        loss_plot(list(np.linspace(1.0, 0.01, n)), tmp_path / f"{n}.png")
        assert cv2.imread(str(tmp_path / f"{n}.png")) is not None
    held = [(100, 0.5), (300, 0.2), (500, 0.3)]
    loss_plot(list(np.linspace(1.0, 0.01, 500)), tmp_path / "plain.png", held_out=held)
    loss_plot(list(np.linspace(1.0, 0.01, 500)), tmp_path / "kept.png", held_out=held, kept=300)
    plain, kept = cv2.imread(str(tmp_path / "plain.png")), cv2.imread(str(tmp_path / "kept.png"))
    assert plain.shape == kept.shape and (plain != kept).any()  # the kept step's line is drawn
