"""The plots the project writes, as PNG with matplotlib's Agg backend (no display needed):
the training loss, success against the number of demos, and the placement map of a run.

The same inputs give the same bytes (no timestamp in the file), so a resumed run's plots equal
an uninterrupted run's.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from r2rdreamer.geometry.camera import transform_points

COLORS = ("#1450c8", "#dc1e1e", "#28962a", "#962896", "#e08a00", "#008b8b")  # one per series / object
METADATA = {"Software": None}  # no version string: the bytes depend on the data alone


def _figure(size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100)
    return fig, fig.add_subplot()


def _save(fig, path: Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, format="png", metadata=METADATA)


def loss_plot(losses: list[float], path: Path, size: tuple[float, float] = (6.4, 3.6),
              held_out: list[tuple[int, float]] | None = None, kept: int | None = None) -> None:
    """The training loss against the step (log scale): every step in grey, the running mean
    over about 2 % of the steps in blue, and ``held_out`` ``(step, loss)`` points, when given,
    joined in orange; ``kept``: the step whose weights the run saved (``policy train
    --keep-best``), a dashed line."""
    fig, ax = _figure(size)
    y = np.maximum(np.asarray(losses, np.float64), 1e-8)
    if len(y):
        steps = np.arange(1, len(y) + 1)
        k = max(1, len(y) // 50)
        ax.plot(steps, y, color="#bdbdbd", linewidth=0.6, label="per step")
        if len(y) >= k:
            mean = np.convolve(y, np.ones(k) / k, mode="valid")
            ax.plot(steps[k - 1:], mean, color=COLORS[0], linewidth=1.6, label=f"mean of {k}")
        if held_out:
            at, value = zip(*held_out)
            ax.plot(at, np.maximum(value, 1e-8), "o-", color=COLORS[4], markersize=3, linewidth=1.2,
                    label="held-out demos")
        if kept is not None:
            ax.axvline(kept, color=COLORS[4], linestyle="--", linewidth=1.0, label=f"weights kept (step {kept})")
        ax.set_yscale("log")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"{len(y)} steps, last mean {y[-k:].mean():.4g}", fontsize=9)
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.grid(True, which="both", alpha=0.3)
    _save(fig, path)


def success_plot(series: dict[str, list[tuple[float, float, float, float]]], path: Path, title: str = "",
                 size: tuple[float, float] = (6.4, 4.0)) -> None:
    """Success rate against the number of source demos, one colour per series.

    Args:
        series: name -> points ``(source demos, rate, ci_low, ci_high)``, rates in [0, 1]; a
            series with several points is joined by a line, every point has its interval bar.
        path: the PNG written. The x axis is logarithmic (1 to the largest count).
    """
    fig, ax = _figure(size)
    for i, (name, points) in enumerate(series.items()):
        pts = np.asarray(sorted(points), np.float64).reshape(-1, 4)
        c = COLORS[i % len(COLORS)]
        err = np.vstack([pts[:, 1] - pts[:, 2], pts[:, 3] - pts[:, 1]])
        ax.errorbar(pts[:, 0], pts[:, 1], yerr=err, color=c, marker="o", markersize=7 + 3 * i,
                    markerfacecolor=c if i == 0 else "none", linestyle="-" if len(pts) > 1 else "none",
                    linewidth=1.6, capsize=4, label=name)
    ticks = sorted({p[0] for pts in series.values() for p in pts})
    ax.set_xscale("log")
    if ticks:
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.set_xlim(0.8, max(ticks) * 1.25)
    ax.set_ylim(-0.03, 1.03)
    ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0], ["0%", "25%", "50%", "75%", "100%"])
    ax.set_xlabel("source demos")
    ax.set_ylabel("full success (95% interval)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    _save(fig, path)


def placement_map(path: Path, pivots: Mapping[str, np.ndarray], placements: Iterable[Mapping[str, np.ndarray]],
                  table: tuple[float, float, float, float],
                  evaluation: Iterable[Mapping[str, np.ndarray]] | None = None) -> None:
    """The table seen from above, as from the robot's base (world x away from the robot, up;
    world y to the left), metric axes: the table's outline (``table`` = ``x0, x1, y0, y1``,
    metres), each object's source centre (``pivots``, a black ring), where each augmented demo
    moved it (``placements``: per demo ``{name: edit transform (4, 4)}`` applied to the source
    centre, a dot), the box those placements span (dashed), and, when given, the evaluation
    configurations' object positions (``evaluation``: ``{name: T_world_obj}``, crosses)."""
    from matplotlib.patches import Rectangle

    x0, x1, y0, y1 = table
    aspect = (x1 - x0) / max(y1 - y0, 1e-6)
    fig, ax = _figure((6.4, float(np.clip(6.4 * aspect, 3.0, 9.0))))
    ax.add_patch(Rectangle((y0, x0), y1 - y0, x1 - x0, fill=False, edgecolor="#555555", linewidth=1.2,
                           label="table"))
    centres = {k: np.asarray(v, dtype=np.float64) for k, v in pivots.items()}
    names = sorted(centres)
    moved: dict[str, list[np.ndarray]] = {n: [] for n in names}
    for placement in placements:
        for name, T in placement.items():
            if name in centres:
                T = np.asarray(T, dtype=np.float64)
                moved[name].append(transform_points(T, centres[name]))
    for i, name in enumerate(names):
        c = COLORS[i % len(COLORS)]
        if moved[name]:
            p = np.asarray(moved[name])
            ax.scatter(p[:, 1], p[:, 0], s=10, color=c, label=f"{name} ({len(p)} placements)")
            lo, hi = p.min(axis=0), p.max(axis=0)
            ax.add_patch(Rectangle((lo[1], lo[0]), hi[1] - lo[1], hi[0] - lo[0], fill=False, edgecolor=c,
                                   linestyle="--", linewidth=0.9))
        ax.scatter([centres[name][1]], [centres[name][0]], s=90, facecolors="none", edgecolors="black", linewidths=1.5)
    if evaluation is not None:
        for j, config in enumerate(evaluation):
            for name, T in config.items():
                if name in centres:
                    T = np.asarray(T, dtype=np.float64)
                    ax.scatter([T[1, 3]], [T[0, 3]], marker="x", s=22, color=COLORS[names.index(name) % len(COLORS)],
                               alpha=0.6, label="evaluation configurations" if j == 0 and name == names[0] else None)
    ax.scatter([], [], s=90, facecolors="none", edgecolors="black", label="source centre")
    ax.set_xlim(y1 + 0.02, y0 - 0.02)  # +y on the left, as seen from the robot's base
    ax.set_ylim(x0 - 0.02, x1 + 0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("world y (m)")
    ax.set_ylabel("world x (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    _save(fig, path)
