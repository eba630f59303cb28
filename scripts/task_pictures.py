"""Write docs/tasks/<task>.png: first and last frame of a scripted source demo (front camera).

    .venv/bin/python scripts/task_pictures.py
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

import r2rdreamer.sim  # noqa: F401  (offscreen GL backend)
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.expert import densify
from r2rdreamer.sim.record import run_episode
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS

OUT = Path(__file__).resolve().parents[1] / "docs" / "tasks"


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name in TASKS:
        task = make_task(name)
        env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (640, 480))
        env.reset(task.sample_poses(np.random.default_rng(0)))
        first = env.observe(with_depth=False, with_masks=False)["front"][0]
        commands, grippers = densify(env.T_world_ee(), 0.0, task.expert(env.object_poses(), env.T_world_ee()), task.fps)
        run_episode(env, commands, grippers, None)
        last = env.observe(with_depth=False, with_masks=False)["front"][0]
        ok, reason = env.success()
        picture = np.concatenate([first, np.full((480, 8, 3), 255, np.uint8), last], axis=1)
        cv2.imwrite(str(OUT / f"{name}.png"), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
        print(f"{name}: {'success' if ok else 'FAILED'} ({reason}) -> {OUT / (name + '.png')}")
        env.close()


if __name__ == "__main__":
    main()
