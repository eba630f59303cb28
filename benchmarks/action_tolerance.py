"""How precise must a policy be? A recorded sim demo's actions replayed with a constant offset.

For one episode of a simulator dataset (absolute EE-pose actions, simulator provenance), the
commanded positions of frames ``--frames A:B`` are shifted by each offset along one world axis
(metres; frames outside the window are played as recorded), and the simulator judges each
replay. The window is chosen by the reader (e.g. one carry-and-place of ``plan``'s parse):
the result is the band of offsets in which the task still succeeds, the precision a policy
must reach there. The band's ends are also given in image pixels: how far the commanded
position at the window's last frame moves in each of the episode's cameras (at the dataset's
image size) when shifted by them, which is the precision an image policy at that size must read
off its image. It does not say how the error of a policy is distributed.

    .venv/bin/python benchmarks/action_tolerance.py DATASET --frames 51:124 --axis y
        [--offsets=-0.02,-0.01,0,0.01,0.02] [--episode 0]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from r2rdreamer.geometry.camera import project, transform_points
from r2rdreamer.geometry.se3 import invert
from r2rdreamer.io import open_dataset
from r2rdreamer.io.metadata import camera_calibration
from r2rdreamer.sim.replay import Judge, check_replayable

AXES = {"x": 0, "y": 1, "z": 2}


def offsets_band(outcomes: dict[float, bool]) -> tuple[float, float] | None:
    """The widest interval of offsets around 0 in which every replay succeeded (None when 0 fails)."""
    ds = sorted(outcomes)
    if not outcomes.get(0.0, False):
        return None
    i = j = ds.index(0.0)
    while i > 0 and outcomes[ds[i - 1]]:
        i -= 1
    while j < len(ds) - 1 and outcomes[ds[j + 1]]:
        j += 1
    return ds[i], ds[j]


def band_in_pixels(episode, p_world: np.ndarray, axis: int, band: tuple[float, float]) -> dict[str, list[float]]:
    """Per camera of ``episode``, how many pixels the world point ``p_world (3,)`` moves in the
    image when shifted by each end of ``band`` (metres) along world ``axis``: ``[lo, hi]``."""
    out = {}
    for name, cam in episode.cameras.items():
        cal = camera_calibration(cam)
        if cal.T_world_cam is None:  # a moving camera: no one pose to project with
            continue
        cam_from_world = invert(cal.T_world_cam)
        points = np.repeat(p_world[None], 3, axis=0)
        points[1, axis] += band[0]
        points[2, axis] += band[1]
        uv = project(cal.K, transform_points(cam_from_world, points))
        out[name] = [round(float(np.linalg.norm(uv[i] - uv[0])), 2) for i in (1, 2)]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--frames", required=True, help="A:B, the frames whose commands are shifted")
    ap.add_argument("--axis", choices=tuple(AXES), default="y")
    ap.add_argument("--offsets", default="-0.03,-0.02,-0.015,-0.01,-0.0075,-0.005,0,0.005,0.01,0.015,0.02,0.025,0.03")
    ap.add_argument("--episode", type=int, default=0)
    args = ap.parse_args()
    episode = open_dataset(args.dataset).episode(args.episode)
    start = check_replayable(episode)
    a, b = (int(v) for v in args.frames.split(":"))
    commands, grippers = episode.action_spec.decode(episode.actions)
    judge, outcomes = Judge(), {}
    for d in sorted({0.0, *(float(v) for v in args.offsets.split(","))}):
        shifted = commands.copy()
        shifted[a:b, AXES[args.axis], 3] += d
        r = judge.replay_commands(start.task, start.poses, start.q_start, shifted, grippers, episode.episode_id)
        outcomes[d] = r.success
        print(f"{args.axis} {1000 * d:+6.1f} mm: {'solved' if r.success else 'failed'} ({r.reason})", flush=True)
    band = offsets_band(outcomes)
    pixels = None if band is None else band_in_pixels(episode, commands[b - 1, :3, 3], AXES[args.axis], band)
    for name, (lo, hi) in (pixels or {}).items():
        w, h = episode.cameras[name].image_size
        print(f"the band's ends move the commanded point at frame {b - 1} by {lo:.2f} and {hi:.2f} px in {name} "
              f"({w}x{h})")
    print(json.dumps({"task": start.task, "episode": episode.episode_id, "frames": [a, b], "axis": args.axis,
                      "band_mm": None if band is None else [round(1000 * band[0], 1), round(1000 * band[1], 1)],
                      "band_px": pixels, "outcomes_mm": {f"{1000 * d:.1f}": ok for d, ok in outcomes.items()}}))


if __name__ == "__main__":
    main()
