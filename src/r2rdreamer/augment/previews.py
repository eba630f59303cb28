"""Previews a user looks at before training on a run: a side-by-side video per augmented episode
(source | control | holes | completed) and a top-down map of where the objects were placed."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.editing.plan import EditPlan
from r2rdreamer.core.episode import Episode
from r2rdreamer.augment.render import control_stream
from r2rdreamer.core.framestore import FrameStore
from r2rdreamer.utils.video import write_video

PANEL_HEIGHT = 240
COLORS = [(230, 159, 0), (86, 180, 233), (0, 158, 115), (240, 228, 66), (0, 114, 178), (213, 94, 0), (204, 121, 167)]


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


def placement_map(path: Path, pivots: dict[str, np.ndarray], placements: Iterable[dict[str, np.ndarray]],
                  table: tuple[float, float, float, float], pixels_per_m: float = 800.0) -> None:
    """``path`` (PNG): the table seen from above (x up, y left, as from the robot's base),
    each object's source centre as a ring and, per augmented demo (``{name: initial
    transform (4, 4)}``), where that centre was moved to as a dot."""
    x0, x1, y0, y1 = table
    w, h = int((y1 - y0) * pixels_per_m) + 1, int((x1 - x0) * pixels_per_m) + 1
    scale = min(1.0, 900.0 / max(w, h))
    w, h, ppm = max(64, int(w * scale)), max(64, int(h * scale)), pixels_per_m * scale
    img = np.full((h, w, 3), 255, np.uint8)

    def px(p: np.ndarray) -> tuple[int, int]:
        return int(round((y1 - p[1]) * ppm)), int(round((x1 - p[0]) * ppm))

    pivots = {k: np.asarray(v, dtype=np.float64) for k, v in pivots.items()}
    names = sorted(pivots)
    for placement in placements:
        for name, T in placement.items():
            if name in pivots:
                T = np.asarray(T, dtype=np.float64)
                c = COLORS[names.index(name) % len(COLORS)]
                cv2.circle(img, px(T[:3, :3] @ pivots[name] + T[:3, 3]), 3, c, -1, cv2.LINE_AA)
    for i, name in enumerate(names):
        c = COLORS[i % len(COLORS)]
        cv2.circle(img, px(pivots[name]), 8, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.putText(img, name, (8, 18 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.45, c, 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
