"""Does the evaluation see what training saw? The simulator's render at a demo's start against
the demo's recorded first frame.

``policy eval`` feeds the policy frames the simulator renders itself; training read the
recorded (video-encoded) frames. A policy that ignores the image cannot show a difference
between the two, one that follows it can. For a trained run, this resets the simulator at
the first training demo's configuration, renders the policy's camera at the policy's size,
and compares it with that demo's recorded first frame and with episode 1's (another scene):
mean absolute difference in 0-255 levels, over the whole image and over the pixels where the
two recorded scenes differ (the moved objects), plus the joint state against the recorded one.

    .venv/bin/python benchmarks/render_match.py RUN
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

SCENE_DIFF = 30  # levels: a pixel where the two recorded scenes differ by more belongs to a moved object


def main() -> None:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from r2rdreamer.policy.rollout import sim_camera
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.tasks import make_task

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    args = ap.parse_args()
    meta = json.loads((args.run / "run.json").read_text())
    if meta.get("source_configuration") is None or meta.get("episodes", 1) < 2:
        raise SystemExit(f"error: {args.run}: needs a simulator run trained on two or more demos")
    data = LeRobotDataset(f"local/{Path(meta['dataset']).name}", root=meta["dataset"], video_backend="pyav")
    first = [int(data.meta.episodes[e]["dataset_from_index"]) for e in (0, 1)]
    rec = [data[i][meta["camera_key"]].permute(1, 2, 0).numpy() * 255.0 for i in first]
    camera, spec = sim_camera(meta, args.run)
    h, w = meta["image_hw"]
    env = TabletopEnv(make_task(meta["task"]), (spec,), (w, h))
    try:
        env.reset({k: np.asarray(v) for k, v in meta["source_configuration"].items()})
        render = env.observe(with_depth=False, with_masks=False)[camera][0].astype(np.float32)
        joints = env.joint_positions()
    finally:
        env.close()
    moved = np.abs(rec[1] - rec[0]).max(-1) > SCENE_DIFF
    row = {"run": str(args.run), "image_hw": [h, w],
           "render_vs_own": round(float(np.abs(render - rec[0]).mean()), 2),
           "render_vs_other": round(float(np.abs(render - rec[1]).mean()), 2),
           "scenes_differ_share": round(float(moved.mean()), 4),
           "on_moved_render_vs_own": round(float(np.abs(render - rec[0])[moved].mean()), 1),
           "on_moved_render_vs_other": round(float(np.abs(render - rec[1])[moved].mean()), 1),
           "joint_error_rad": round(float(np.abs(joints - data[first[0]]["observation.state"].numpy()[:len(joints)]).max()), 4)}
    print(f"{args.run}: the render at demo 0's start is {row['render_vs_own']} levels from its recorded first frame "
          f"and {row['render_vs_other']} from demo 1's; on the {100 * row['scenes_differ_share']:.1f}% of pixels where "
          f"the two scenes differ, {row['on_moved_render_vs_own']} and {row['on_moved_render_vs_other']}; "
          f"joints within {row['joint_error_rad']} rad")
    print(json.dumps(row))


if __name__ == "__main__":
    main()
