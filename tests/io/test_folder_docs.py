"""The complete folder-format example in docs/formats.md is a valid episode."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np

from r2rdreamer.io import open_dataset

DOC = Path(__file__).resolve().parents[2] / "docs" / "formats.md"


def test_documented_episode_json_loads(tmp_path):
    blocks = re.findall(r"```json\n(.*?)```", DOC.read_text(), flags=re.S)
    doc = json.loads(blocks[0])
    ep_dir = tmp_path / "my_episode"
    for sub in ("rgb/front", "depth/front"):
        (ep_dir / sub).mkdir(parents=True)
    for t in range(3):
        cv2.imwrite(str(ep_dir / f"rgb/front/{t:06d}.png"), np.full((480, 640, 3), 80 + t, np.uint8))
        cv2.imwrite(str(ep_dir / f"depth/front/{t:06d}.png"), np.full((480, 640), 900, np.uint16))
    (ep_dir / "episode.json").write_text(json.dumps(doc))
    ep = open_dataset(ep_dir).episode(0)
    assert ep.num_frames == 3 and ep.robot.joint_positions.shape == (3, 7)
    assert ep.cameras["front"].image_size == (640, 480)
    assert abs(float(ep.cameras["front"].depth[1][0, 0]) - 0.9) < 1e-6
    T_world_ee, gripper = ep.action_spec.decode(ep.actions)
    np.testing.assert_allclose(T_world_ee[0, :3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-5)
    assert gripper.tolist() == [0.0, 0.0, 1.0]
