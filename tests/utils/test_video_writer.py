"""The one video writer: H.264 / yuv420p MP4 a browser plays, written whole or not at all."""

import av
import numpy as np
import pytest

from r2rdreamer.utils.video import VideoWriter, write_video


def test_writes_h264_yuv420p_every_frame_quietly(tmp_path, capfd):
    frames = [np.full((45, 61, 3), 10 * i, np.uint8) for i in range(12)]  # odd sizes: padded by one pixel
    path = tmp_path / "clip.mp4"
    assert write_video(path, iter(frames), fps=10) == 12
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        assert (s.codec_context.name, s.codec_context.pix_fmt, s.width, s.height) == ("h264", "yuv420p", 62, 46)
        decoded = [f.to_ndarray(format="rgb24") for f in c.decode(s)]
    assert len(decoded) == 12 and abs(int(decoded[5][:45, :61].mean()) - 50) <= 3
    assert "libx264" not in capfd.readouterr().err  # the encoder's banner stays off stderr


def test_a_failed_video_leaves_no_file(tmp_path):
    path = tmp_path / "clip.mp4"
    with pytest.raises(ValueError, match="frame 1"):
        with VideoWriter(path, 10) as w:
            w.write(np.zeros((32, 32, 3), np.uint8))
            w.write(np.zeros((16, 16, 3), np.uint8))  # another size
    assert not path.exists() and not list(tmp_path.iterdir())
