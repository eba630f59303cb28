"""Training reads lerobot's own items; the frame cache only decodes each episode's video once
and reads each windowed column once: the items it serves are the same as lerobot's, bytes and
all."""

import os

import torch

from r2rdreamer.policy.frames import FrameCache


def test_cached_items_equal_lerobots_own(dataset, tmp_path):
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    deltas = {"observation.images.front": [-0.1, 0.0], "observation.state": [-0.1, 0.0],
              "action": [i / 10 for i in range(-1, 15)]}

    def load(deltas):
        return LeRobotDataset("local/src", root=dataset, delta_timestamps=deltas, video_backend="pyav")

    camera = "observation.images.front"
    # Diffusion Policy's two observation frames, and pi0's one (no offsets: lerobot gives (C, H, W))
    for name, window in (("two", deltas), ("one", {"action": deltas["action"]})):
        plain, cached = load(window), load(window)
        cache = FrameCache(cached, tmp_path / name, keys={camera}).install()
        n = len(plain)
        for i in (0, 1, n // 2, n - 2, n - 1):  # padded at both ends too
            a, b = plain[i], cached[i]
            skipped = set(plain.meta.video_keys) - {camera}  # the depth video: not decoded, not served
            assert skipped and b.keys() == a.keys() - skipped
            for k in b:
                v = a[k]
                if isinstance(v, torch.Tensor):
                    assert v.shape == b[k].shape and v.dtype == b[k].dtype and torch.equal(v, b[k]), k
                else:
                    assert v == b[k], k
        assert list((tmp_path / name).glob("*.npy"))  # decoded once, on disk
        assert len(cache._maps) == 1
        windowed = {k for k in window if k != camera}  # served from columns read once
        assert {k for k, col in cache._columns.items() if col is not None} == windowed
