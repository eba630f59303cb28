"""Control-frame rate at 640x480 on one core against a straightforward reference in the same
process, and peak memory of a whole control video streamed for two episode lengths.

    .venv/bin/python benchmarks/projection.py [--repeats 5] [--stream 100 1000]

Scenes: the pot_food source frame from the front camera (small objects) and from a closer
camera (3 objects of 0.9k / 12k / 24k points, ~300k points in all: the size the target is
stated for). Each frame runs every operator (z-buffer of objects + robot + environment, HPR,
backside proxy, CamVis, Q_self, Q_ext, black fill).

- ``frame``: one frame from scratch, the environment rendered inside it.
- ``stream``: a frame of a control video, whose static environment layer is rendered once per
  target camera (``ControlVideo``); this is the rate the pipeline runs at.
- reference: numpy ``np.minimum.at`` z-buffer of every point + scipy ConvexHull HPR on every
  object's full point set (no occlusion masks at all, so it is a lower bound on its cost).
- the accuracy cost of the speed: HPR on the voxel-downsampled cloud (at most
  ``HPR_MAX_POINTS`` representatives, what the pipeline runs) against exact HPR on every point
  of each object: the share of points whose visibility agrees and the IoU of the visible sets.

The stream part records one pot_food demo at 640x480, loops it to N frames, and streams the
control video of an edit (objects moved, arm as recorded) through ``SourceScene`` +
``ControlVideo`` in a fresh process per N, reporting peak RSS; the ratio is printed last.
Targets: >= 60 control frames/s and >= 10x the reference; peak memory independent of N.
"""

from __future__ import annotations

import sys

sys.path.insert(0, "tests")  # the simulated source frame builder shared with the tests

import argparse
import json
import resource
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

SIZE = (640, 480)


def reference_frame(points_cam: np.ndarray, K: np.ndarray, objects_cam: list[np.ndarray]) -> np.ndarray:
    from scipy.spatial import ConvexHull

    from r2rdreamer.geometry.camera import project

    w, h = SIZE
    uv = np.rint(project(K, points_cam)).astype(int)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h) & (points_cam[:, 2] > 0)
    zbuf = np.full(w * h, np.inf)
    np.minimum.at(zbuf, uv[ok, 1] * w + uv[ok, 0], points_cam[ok, 2])
    for p in objects_cam:  # HPR per object on the full set
        norm = np.linalg.norm(p, axis=1, keepdims=True)
        flipped = p + 2 * (norm.max() * 100 - norm) * p / norm
        ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
    return zbuf


def rate(fn, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return repeats / (time.perf_counter() - t0)


def hpr_agreement(objects_cam: list[np.ndarray]) -> list[dict]:
    """Per object: voxel-downsampled HPR against exact HPR on the full point set."""
    from r2rdreamer.projection.occlusion import hidden_point_removal

    out = []
    for p in objects_cam:
        fast, exact = hidden_point_removal(p), hidden_point_removal(p, max_points=len(p) + 1)
        out.append({"points": len(p), "agree": float((fast == exact).mean()),
                    "visible_iou": float((fast & exact).sum() / max(1, (fast | exact).sum()))})
    return out


def frame_rates(camera, repeats: int) -> dict:
    from r2rdreamer.geometry.camera import transform_points
    from r2rdreamer.geometry.se3 import invert
    from r2rdreamer.projection.render import project_frame, render_environment
    from _scene_frame import scene_frame

    f = scene_frame("pot_food", SIZE, camera=camera)
    env, objects, K, T = f.lifted.environment, f.objects, f.K, f.T_world_cam
    layer = render_environment(env.points, env.colors, K, T, SIZE)
    T_cam_world = invert(T)
    all_cam = transform_points(T_cam_world, np.concatenate([env.points, f.robot.points] + [o.points for o in objects.values()]))
    objects_cam = [transform_points(T_cam_world, o.points) for o in objects.values()]
    return {
        "points": len(all_cam), "object_points": [len(o.points) for o in objects.values()],
        "reference": rate(lambda: reference_frame(all_cam, K, objects_cam), repeats),
        "frame": rate(lambda: project_frame(objects, f.robot, render_environment(env.points, env.colors, K, T, SIZE),
                                            K, T, SIZE), repeats),
        "stream": rate(lambda: project_frame(objects, f.robot, layer, K, T, SIZE), repeats),
        "hpr": hpr_agreement(objects_cam),
    }


def looped(episode, n: int):
    """``episode`` played forwards and backwards until it has ``n`` frames (frames load lazily)."""
    import dataclasses

    from r2rdreamer.core.frames import LoaderFrames

    m = episode.num_frames
    idx = np.array([t % (2 * m - 2) if t % (2 * m - 2) < m else 2 * m - 2 - t % (2 * m - 2) for t in range(n)])

    def loop(frames):
        return None if frames is None else LoaderFrames(n, lambda t: frames[int(idx[t])], frames.frame_shape, frames.dtype)

    cams = {k: dataclasses.replace(c, rgb=loop(c.rgb), depth=loop(c.depth), masks=loop(c.masks),
                                   T_world_cam=c.T_world_cam[idx]) for k, c in episode.cameras.items()}
    r = episode.robot
    robot = dataclasses.replace(r, joint_positions=r.joint_positions[idx], gripper=None if r.gripper is None else r.gripper[idx],
                                T_world_ee=None if r.T_world_ee is None else r.T_world_ee[idx])
    return dataclasses.replace(episode, cameras=cams, robot=robot, actions=episode.actions[idx])


def stream_child(path: str, n: int) -> None:
    """Stream the control video of an ``n``-frame loop of the dataset at ``path``; print JSON."""
    from r2rdreamer.io import open_dataset
    from r2rdreamer.projection.video import ControlVideo, FrameEdit
    from r2rdreamer.robot.model import robot_model
    from r2rdreamer.scene.source import SourceScene

    episode = looped(next(iter(open_dataset(Path(path)))), n)
    source = SourceScene(episode, robot_model(episode.robot.description)).prepare(stride=5)
    video = ControlVideo(source)
    shift = np.eye(4)
    shift[:3, 3] = [0.0, 0.06, 0.0]
    g = episode.robot.gripper
    edits = (FrameEdit(t, episode.robot.joint_positions[t], float(g[t]), {k: shift for k in episode.object_names})
             for t in range(n))
    t0, holes = time.perf_counter(), 0.0
    for frame in video.frames(edits):
        holes += float(frame.unknown.mean())
    dt = time.perf_counter() - t0
    print(json.dumps({"frames": n, "fps": n / dt, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "unknown": holes / n}))


def stream_memory(lengths: list[int]) -> list[dict]:
    from r2rdreamer.io import write_dataset
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.record import record_demo
    from r2rdreamer.sim.tasks import make_task
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    task = make_task("pot_food")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], SIZE)
    rec = record_demo(env, task.sample_poses(np.random.default_rng(0)), "episode_000000", seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demo.hdf5"
        write_dataset([rec.episode], path, "hdf5")
        rec.store.close()
        env.close()
        out = []
        for n in lengths:
            cmd = [sys.executable, __file__, "--child", str(path), str(n)]
            res = subprocess.run(cmd, capture_output=True, text=True, check=True)
            out.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stream", type=int, nargs="*", default=[100, 1000])
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    torch.set_num_threads(1)
    import numba

    numba.set_num_threads(1)
    if args.child:
        stream_child(args.child[0], int(args.child[1]))
        return
    from _scene_frame import CLOSE_CAMERA
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    results = {}
    for name, camera in (("front", DEFAULT_CAMERAS[0]), ("close", CLOSE_CAMERA)):
        r = results[name] = frame_rates(camera, args.repeats)
        print(f"[{name}] {r['points']} points, objects {r['object_points']}, robot, environment; 640x480, 1 thread")
        print(f"  reference (np.minimum.at z-buffer + full ConvexHull HPR): {r['reference']:.1f} frames/s")
        print(f"  project_frame, environment rendered in the frame: {r['frame']:.1f} control frames/s")
        print(f"  project_frame in a stream (environment layer cached): {r['stream']:.1f} control frames/s")
        for h in r["hpr"]:
            print(f"  HPR accuracy, {h['points']} points: downsampled agrees with exact HPR on {h['agree']:.1%} of "
                  f"points, visible-set IoU {h['visible_iou']:.3f}")
    if args.stream:
        runs = stream_memory(args.stream)
        for r in runs:
            print(f"stream {r['frames']} frames (SourceScene + ControlVideo, lifting included): {r['fps']:.1f} fps, "
                  f"peak RSS {r['peak_rss_mb']:.0f} MB, unknown pixels {r['unknown']:.1%}")
        print(f"peak memory ratio {runs[-1]['frames']}/{runs[0]['frames']} frames: "
              f"{runs[-1]['peak_rss_mb'] / runs[0]['peak_rss_mb']:.2f} (target ~1)")
    close = results["close"]
    for name, r in results.items():
        print(f"[{name}] ratio frame/reference {r['frame'] / r['reference']:.2f}, stream/reference "
              f"{r['stream'] / r['reference']:.2f}")
    print(f"target scene (close): {close['stream']:.1f} control frames/s (target >= 60), "
          f"ratio stream/reference {close['stream'] / close['reference']:.2f} (target >= 10)")


if __name__ == "__main__":
    main()
