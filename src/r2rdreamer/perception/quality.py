"""Segmentation quality against ground-truth masks (the simulator writes them): IoU per
object per frame, summarised over frame ranges so a failure's where and when are visible."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def iou(pred: np.ndarray, truth: np.ndarray) -> float:
    """Intersection over union of two ``bool`` masks (1 when both are empty)."""
    union = np.logical_or(pred, truth).sum()
    return 1.0 if union == 0 else float(np.logical_and(pred, truth).sum() / union)


@dataclass
class IoUReport:
    """Per-frame IoU of each object (``object id -> list``), in frame order."""

    names: dict[int, str]
    per_frame: dict[int, list[float]] = field(default_factory=dict)

    def add(self, labels: np.ndarray, truth: np.ndarray) -> None:
        for i in self.names:
            self.per_frame.setdefault(i, []).append(iou(labels == i, truth == i))

    def mean(self, object_id: int | None = None) -> float:
        """One object's mean over frames, or (None) the mean of the objects' means."""
        if object_id is not None:
            return float(np.mean(self.per_frame[object_id]))
        return float(np.mean([self.mean(i) for i in self.per_frame]))

    def ranges(self, parts: int = 4) -> list[tuple[int, int]]:
        n = len(next(iter(self.per_frame.values()), []))
        edges = np.linspace(0, n, min(parts, max(n, 1)) + 1).astype(int)
        return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]

    def to_dict(self, parts: int = 4) -> dict:
        out = {"mean": round(self.mean(), 4), "objects": {}}
        for i, values in self.per_frame.items():
            v = np.asarray(values)
            out["objects"][self.names[i]] = {
                "id": i, "mean": round(float(v.mean()), 4), "min": round(float(v.min()), 4),
                "worst_frame": int(v.argmin()),
                "ranges": {f"{a}-{b - 1}": round(float(v[a:b].mean()), 4) for a, b in self.ranges(parts)}}
        return out

    def lines(self, parts: int = 4) -> list[str]:
        """A table: one row per object, its mean over each frame range, the whole mean and the worst frame."""
        ranges = self.ranges(parts)
        head = ["object", *[f"{a}-{b - 1}" for a, b in ranges], "mean", "min (frame)"]
        rows = [head]
        for i, values in self.per_frame.items():
            v = np.asarray(values)
            rows.append([self.names[i], *[f"{v[a:b].mean():.3f}" for a, b in ranges], f"{v.mean():.3f}",
                         f"{v.min():.3f} ({int(v.argmin())})"])
        rows.append(["all objects", *[""] * len(ranges), f"{self.mean():.3f}", ""])
        widths = [max(len(r[k]) for r in rows) for k in range(len(head))]
        return ["  ".join(c.ljust(wd) for c, wd in zip(r, widths)).rstrip() for r in rows]
