"""SVT-AV1 (lerobot's default encoder) raises its threads, and the one that opens it, to
``SCHED_FIFO`` 99 when it may (as root); our writers hand them back to ``SCHED_OTHER``, so no
process started afterwards inherits a real-time policy."""

from __future__ import annotations

import os

import numpy as np
import pytest

from r2rdreamer.utils.scheduling import REALTIME, drop_realtime

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self/task") or not REALTIME,
                                reason="thread scheduling policies are read from Linux's /proc")


def realtime_threads() -> list[int]:
    out = []
    for tid in os.listdir("/proc/self/task"):
        try:
            if os.sched_getscheduler(int(tid)) in REALTIME:
                out.append(int(tid))
        except ProcessLookupError:
            continue
    return out


def _svt_encode(path) -> None:
    import av

    with av.open(str(path), "w") as box:
        stream = box.add_stream("libsvtav1", rate=10)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for i in range(4):
            frame = av.VideoFrame.from_ndarray(np.full((48, 64, 3), 40 * i, np.uint8), format="rgb24")
            for packet in stream.encode(frame):
                box.mux(packet)
        for packet in stream.encode():
            box.mux(packet)


def test_drop_realtime_undoes_what_the_svt_encoder_does(tmp_path):
    drop_realtime()
    _svt_encode(tmp_path / "x.mp4")
    if not realtime_threads():
        pytest.skip("the encoder could not raise its threads here (not root): nothing to undo")
    assert os.sched_getscheduler(0) in REALTIME  # the opening thread itself, which children would inherit
    assert drop_realtime() > 0
    assert realtime_threads() == []


@pytest.mark.parametrize("parallel", [True, False], ids=["encoder-processes", "in-process"])
def test_writing_a_lerobot_dataset_leaves_no_thread_real_time(episodes, tmp_path, parallel):
    from r2rdreamer.io.lerobot_writer import write_lerobot

    drop_realtime()
    write_lerobot(iter(episodes[:1]), tmp_path / "ds", parallel_encoding=parallel)
    assert realtime_threads() == []
