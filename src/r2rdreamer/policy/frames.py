"""Video frames for policy training, decoded once per episode instead of once per sample.

lerobot's ``LeRobotDataset`` decodes each sample's frames from its episode's video with a
seek (measured here: 46 ms a sample for two 64x64 frames of an AV1 video, with another job on
the cores: about 0.37 s of a batch of 8, half a CPU training step). ``FrameCache`` decodes
each camera's video of an episode once, in order and in chunks, with lerobot's own
``decode_video_frames``, into a ``uint8`` memory map on disk (memory does not grow with the
dataset), and serves lerobot's reader from it. The windows of numeric columns (the action
chunk, the observed states) come from each column read once into one tensor instead of an
Arrow query per sample (about 7% of a CPU training step at 64x64, in a profile of ``long64``);
at 4 bytes a value that stays small beside the frames. Everything else about an item
(indices, padding, timestamps, task) is still lerobot's; frames and values are the same bytes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

CHUNK = 64  # frames decoded per call (bounds the float buffer lerobot's decoder returns)


class FrameCache:
    """Serves the video frames of ``dataset`` (a ``LeRobotDataset``) from per-episode memory
    maps under ``folder`` (created; remove it when training ends). ``keys``: the video
    features training reads (default all); the others (another camera, a depth video) are
    left out of the items instead of being decoded for nothing. Depth videos that are read
    go through lerobot's own decoder (with its de-quantisation)."""

    def __init__(self, dataset, folder: Path, keys: set[str] | None = None) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.reader = dataset._ensure_reader()
        self.meta = self.reader._meta
        self.keys = set(self.meta.video_keys) if keys is None else set(keys)
        self._decode = self.reader._query_videos
        self._query_column = self.reader._query_hf_dataset
        self._maps: dict[tuple[str, int], np.ndarray] = {}
        self._timestamps: dict[int, np.ndarray] = {}
        self._columns: dict[str, torch.Tensor | None] = {}

    def install(self) -> "FrameCache":
        """Route the reader's video and column-window queries through the cache; returns self."""
        self.reader._query_videos = self.query
        self.reader._query_hf_dataset = self.query_rows
        return self

    def query_rows(self, query_indices: dict[str, list[int]]) -> dict[str, torch.Tensor]:
        """Rows ``(T, *shape)`` per non-video key at absolute dataset indices, as lerobot's
        ``_query_hf_dataset`` returns them."""
        out = {}
        relative = self.reader._absolute_to_relative_idx
        for key, rows in query_indices.items():
            if key in self.meta.video_keys:
                continue
            column = self._column(key)
            if column is None:
                out.update(self._query_column({key: rows}))
                continue
            out[key] = column[rows if relative is None else [relative[i] for i in rows]]
        return out

    def _column(self, key: str) -> torch.Tensor | None:
        """The whole numeric column ``key`` as one tensor, read once; None for other features
        (images stored in the table, strings), which lerobot keeps serving."""
        if key not in self._columns:
            dtype = self.meta.features.get(key, {}).get("dtype")
            numeric = dtype not in (None, "image", "video", "string")
            self._columns[key] = torch.stack(list(self.reader.hf_dataset[key])) if numeric else None
        return self._columns[key]

    def query(self, query_timestamps: dict[str, list[float]], ep_idx: int) -> dict[str, torch.Tensor]:
        """Frames ``(T, C, H, W)`` per video key at episode-relative timestamps (``(C, H, W)``
        for one), as lerobot's reader returns them (float32 in [0, 1])."""
        out = {}
        for key, stamps in query_timestamps.items():
            if key not in self.keys:
                continue
            if key in self.meta.depth_keys:
                out.update(self._decode({key: stamps}, ep_idx))
                continue
            frames = self._episode(key, ep_idx)
            index = self._index(ep_idx, np.asarray(stamps, np.float64))
            rgb = torch.from_numpy(np.ascontiguousarray(frames[index])).permute(0, 3, 1, 2).float() / 255.0
            out[key] = rgb.squeeze(0)  # as lerobot's reader: one timestamp gives (C, H, W)
        return out

    def _index(self, ep_idx: int, stamps: np.ndarray) -> np.ndarray:
        known = self._timestamps[ep_idx]
        index = np.abs(known[None, :] - stamps[:, None]).argmin(axis=1)
        tol = self.reader._tolerance_s
        if np.any(np.abs(known[index] - stamps) > tol):
            raise ValueError(f"episode {ep_idx}: a queried timestamp is not a frame of the episode")
        return index

    def _episode(self, key: str, ep_idx: int) -> np.ndarray:
        """``uint8 (N, H, W, 3)``: every frame of the episode's ``key`` video, decoded once."""
        if (key, ep_idx) in self._maps:
            return self._maps[(key, ep_idx)]
        from lerobot.datasets.video_utils import decode_video_frames

        ep = self.meta.episodes[ep_idx]
        if ep_idx not in self._timestamps:  # the episode's own frame timestamps, from its rows
            rows = list(range(int(ep["dataset_from_index"]), int(ep["dataset_to_index"])))
            relative = self.reader._absolute_to_relative_idx
            rows = rows if relative is None else [relative[i] for i in rows]
            self._timestamps[ep_idx] = torch.stack(self.reader.hf_dataset[rows]["timestamp"]).numpy().astype(np.float64)
        stamps = self._timestamps[ep_idx]
        offset = float(ep[f"videos/{key}/from_timestamp"])
        path = self.reader.root / self.meta.get_video_file_path(ep_idx, key)
        frames = None
        for a in range(0, len(stamps), CHUNK):
            chunk = decode_video_frames(path, [float(offset + t) for t in stamps[a:a + CHUNK]], self.reader._tolerance_s,
                                        self.reader._video_backend, return_uint8=True)
            chunk = chunk.permute(0, 2, 3, 1).numpy()
            if frames is None:
                name = f"{key.replace('/', '_')}_{ep_idx:06d}.u8"
                frames = np.lib.format.open_memmap(self.folder / f"{name}.npy", mode="w+", dtype=np.uint8,
                                                   shape=(len(stamps), *chunk.shape[1:]))
            frames[a:a + len(chunk)] = chunk
        self._maps[(key, ep_idx)] = frames
        return frames
