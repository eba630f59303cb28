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
