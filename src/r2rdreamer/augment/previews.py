"""Previews a user looks at before training on a run: a side-by-side video per augmented episode
(source | control | holes | completed); the placement map is ``utils.plots.placement_map``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.editing.plan import EditPlan
from r2rdreamer.core.episode import Episode
from r2rdreamer.augment.render import control_stream
from r2rdreamer.core.framestore import FrameStore
from r2rdreamer.utils.video import write_video

PANEL_HEIGHT = 240


def _panel(frame: np.ndarray, height: int, label: str) -> np.ndarray:
    h, w = frame.shape[:2]
    out = cv2.resize(frame, (max(1, round(w * height / h)), height), interpolation=cv2.INTER_AREA)
    cv2.putText(out, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def write_preview(path: Path, source: Episode, camera: str, plan: EditPlan, episode: Episode, store: FrameStore,
                  fps: float) -> None:
    """``path`` (mp4): per edited frame, the source frame it shows, the control frame, the
    hole mask and the completed frame, side by side."""
    src_rgb = source.cameras[camera].rgb
    out = episode.cameras[camera].rgb
    control, holes = store.frames(control_stream(camera), "rgb"), store.frames(control_stream(camera), "masks")

    def rows():
        for t in range(plan.num_frames):
            hole_rgb = np.repeat((holes[t] > 0).astype(np.uint8)[..., None] * 255, 3, axis=2)
            panels = [_panel(np.asarray(src_rgb[int(plan.source_frames[t])]), PANEL_HEIGHT, "source"),
                      _panel(control[t], PANEL_HEIGHT, "control"), _panel(hole_rgb, PANEL_HEIGHT, "holes"),
                      _panel(out[t], PANEL_HEIGHT, "completed")]
            yield np.concatenate(panels, axis=1)

    write_video(path, rows(), fps)
