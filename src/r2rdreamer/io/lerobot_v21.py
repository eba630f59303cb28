"""LeRobot codebase v2.1 export: the layout openpi and GR00T read.

v2.1 keeps one parquet file and one mp4 per episode and camera::

    meta/info.json               codebase_version "v2.1", data_path / video_path templates,
                                 total_episodes / frames / tasks / videos / chunks, chunks_size
    meta/episodes.jsonl          {"episode_index", "tasks", "length"} per episode
    meta/tasks.jsonl             {"task_index", "task"}
    meta/episodes_stats.jsonl    {"episode_index", "stats": {feature: {min, max, mean, std, count}}}
    meta/stats.json              the stats over all episodes (what older readers load)
    data/chunk-CCC/episode_EEEEEE.parquet
    videos/chunk-CCC/VIDEO_KEY/episode_EEEEEE.mp4

``export_v21`` makes it from a v3.0 dataset (what ``write_lerobot`` writes): the tables are split
per episode as they are, and each episode's stretch of a camera's concatenated video is copied
packet by packet (no re-encoding: the frames decode to the same pixels). v2.1 readers decode
every video as RGB, so depth videos and mask images are refused unless ``rgb_only`` drops them.
lerobot 0.6 reads v2.1 no more; its own converter (``lerobot/scripts/convert_dataset_v21_to_v30.py``)
turns an export back into v3.0, which is how the export is tested.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from r2rdreamer.core.episode import Episode
from r2rdreamer.core.errors import InputError
from r2rdreamer.io.base import atomic_output, check_output_path
from r2rdreamer.io.lerobot import DEPTH_PREFIX, MASK_PREFIX, SIDECAR, quiet_lerobot

V21 = "v2.1"
CHUNK = 1000  # episodes per chunk folder, v2.1's default
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
V3_ONLY_INFO = ("data_files_size_in_mb", "video_files_size_in_mb")
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
V21_STATS = ("min", "max", "mean", "std", "count")  # v3's quantiles are not in v2.1


def non_rgb_streams(features: dict[str, dict]) -> list[str]:
    """The depth videos and mask images among a dataset's features."""
    return [k for k in features if k.startswith((DEPTH_PREFIX, MASK_PREFIX))]


def _refuse_streams(streams: list[str], where: str) -> None:
    raise InputError(f"has depth / mask streams ({', '.join(streams)}); lerobot-v2.1 readers (openpi, GR00T) decode "
                     "every video as RGB: pass --rgb-only to export without them, or keep the lerobot (v3.0) format, "
                     "which holds them", where)


def rgb_only_episode(ep: Episode) -> Episode:
    """``ep`` without its cameras' depth and masks."""
    return dataclasses.replace(ep, cameras={n: dataclasses.replace(c, depth=None, masks=None)
                                            for n, c in ep.cameras.items()})


def write_lerobot_v21(episodes: Iterable[Episode], dst: Path, overwrite: bool = False) -> int:
    """Write ``episodes`` as a v2.1 LeRobot dataset at ``dst`` (through a temporary v3.0 one);
    episodes with depth or masks are refused before anything is written (strip them with
    ``rgb_only_episode``)."""
    from r2rdreamer.io.lerobot_writer import write_lerobot

    dst = Path(dst)
    check_output_path(dst, overwrite)
    it: Iterator[Episode] = iter(episodes)
    first = next(it, None)
    if first is None:
        raise InputError("no episodes to write", str(dst))
    streams = [f"{n}.{kind}" for n, c in first.cameras.items()
               for kind, v in (("depth", c.depth), ("masks", c.masks)) if v is not None]
    if streams:
        _refuse_streams(streams, first.episode_id)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{dst.name}.v30-", dir=dst.parent) as tmp:
        v30 = Path(tmp) / dst.name
        write_lerobot(itertools.chain([first], it), v30)
        return export_v21(v30, dst, overwrite=overwrite)


def export_v21(src: Path, dst: Path, rgb_only: bool = False, overwrite: bool = False) -> int:
    """Write the v3.0 LeRobot dataset ``src`` as a v2.1 one at ``dst`` (whole or not at all);
    returns the number of episodes. ``rgb_only``: leave out depth videos and mask images
    (refused with an ``InputError`` when the dataset has them and this is not set)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    src, dst = Path(src), Path(dst)
    quiet_lerobot()
    meta = LeRobotDatasetMetadata(f"local/{src.name}", root=src)
    info = json.loads((src / "meta" / "info.json").read_text())
    dropped = non_rgb_streams(info["features"])
    if dropped and not rgb_only:
        _refuse_streams(dropped, str(src))
    features = {k: v for k, v in info["features"].items() if k not in dropped}
    video_keys = [k for k, v in features.items() if v["dtype"] == "video"]
    episodes = _episode_rows(src)  # with their stats columns, which meta.episodes leaves out
    tasks = meta.tasks  # index: task string, column task_index
    with atomic_output(dst, overwrite) as tmp:
        (tmp / "meta").mkdir(parents=True)
        rows, stats_rows = [], []
        for ep in episodes:
            e = int(ep["episode_index"])
            chunk = e // CHUNK
            _write_episode_table(src, tmp, meta, ep, chunk, dropped)
            for key in video_keys:
                _copy_video_stretch(src / meta.get_video_file_path(e, key),
                                    tmp / VIDEO_PATH.format(episode_chunk=chunk, video_key=key, episode_index=e),
                                    float(ep[f"videos/{key}/from_timestamp"]), float(ep[f"videos/{key}/to_timestamp"]),
                                    meta.fps)
            rows.append({"episode_index": e, "tasks": list(ep["tasks"]), "length": int(ep["length"])})
            stats_rows.append({"episode_index": e, "stats": _episode_stats(ep, features)})
        _write_jsonl(tmp / "meta" / "episodes.jsonl", rows)
        _write_jsonl(tmp / "meta" / "episodes_stats.jsonl", stats_rows)
        _write_jsonl(tmp / "meta" / "tasks.jsonl", [{"task_index": int(i), "task": t}
                                                    for t, i in sorted(tasks["task_index"].items(), key=lambda x: x[1])])
        stats = json.loads((src / "meta" / "stats.json").read_text()) if (src / "meta" / "stats.json").is_file() else {}
        (tmp / "meta" / "stats.json").write_text(json.dumps({k: v for k, v in stats.items() if k in features}, indent=1))
        n = len(rows)
        v21 = {k: v for k, v in info.items() if k not in V3_ONLY_INFO}
        v21.update({"codebase_version": V21, "data_path": DATA_PATH, "video_path": VIDEO_PATH if video_keys else None,
                    "total_episodes": n, "total_frames": int(sum(r["length"] for r in rows)),
                    "total_tasks": len(tasks), "total_videos": n * len(video_keys),
                    "total_chunks": (n - 1) // CHUNK + 1 if n else 0, "chunks_size": CHUNK,
                    "splits": {"train": f"0:{n}"}, "features": features})
        (tmp / "meta" / "info.json").write_text(json.dumps(v21, indent=4))
        if (src / SIDECAR).is_file():  # our calibration and layout travel beside (readers ignore the file)
            shutil.copy(src / SIDECAR, tmp / SIDECAR)
    return n


def _episode_rows(src: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    rows = [r for f in sorted((src / "meta" / "episodes").glob("*/*.parquet")) for r in pq.read_table(f).to_pylist()]
    return sorted(rows, key=lambda r: r["episode_index"])


def _write_jsonl(path: Path, rows: list[dict[str, Any]]) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def _write_episode_table(src: Path, dst: Path, meta, ep, chunk: int, dropped: list[str]) -> None:
    import pyarrow.parquet as pq

    e = int(ep["episode_index"])
    table = pq.read_table(src / meta.get_data_file_path(e))
    index = np.asarray(table.column("episode_index"))
    table = table.filter(index == e).drop_columns([c for c in dropped if c in table.column_names])
    out = dst / DATA_PATH.format(episode_chunk=chunk, episode_index=e)
    out.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, out)


def _episode_stats(ep, features: dict[str, dict]) -> dict[str, dict[str, list]]:
    """The v3 episode row's ``stats/FEATURE/STAT`` columns as v2.1's nested stats."""
    out: dict[str, dict[str, list]] = {}
    for column, value in ep.items():
        if not column.startswith("stats/"):
            continue
        _, feature, stat = column.split("/", 2)
        if stat in V21_STATS and (feature in features or feature in INDEX_COLUMNS):
            out.setdefault(feature, {})[stat] = np.asarray(value).tolist()
    return out


def _copy_video_stretch(src: Path, dst: Path, t0: float, t1: float, fps: float) -> None:
    """Copy the packets of ``src``'s video with timestamps in ``[t0, t1)`` seconds into ``dst``,
    shifted to start at 0 (no re-encoding). Refused when the stretch does not start on a key
    frame (a file not cut at episode boundaries)."""
    import av

    half = 0.5 / fps
    dst.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(src)) as inp, av.open(str(dst), "w") as out:
        s_in = inp.streams.video[0]
        s_out = out.add_stream_from_template(s_in, opaque=True)
        tb = float(s_in.time_base)
        offset = int(round(t0 / tb))
        inp.seek(offset, stream=s_in, backward=True, any_frame=False)
        first = True
        for packet in inp.demux(s_in):
            if packet.pts is None or packet.size == 0:
                continue
            t = packet.pts * tb
            if t < t0 - half:
                continue
            if t >= t1 - half:
                if packet.dts is not None and packet.dts * tb >= t1 + 1.0:  # past any reordered packet
                    break
                continue
            if first and not packet.is_keyframe:
                raise InputError(f"the episode's video does not start on a key frame at {t0:.3f} s; it cannot be "
                                 "split without re-encoding", str(src))
            first = False
            packet.pts -= offset
            if packet.dts is not None:
                packet.dts -= offset
            packet.stream = s_out
            out.mux(packet)
