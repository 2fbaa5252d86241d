"""Rendering: frames are not blank, the arm moves between them, and the file is H.264."""

import subprocess

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np

from dezniro import runner
from dezniro.tasks import load


def test_video_frames_show_the_arm_moving(tmp_path):
    sc = load("arm-pid", ["video.width=320", "video.height=240", "video.fps=10"])
    runner.execute(sc, tmp_path, video=True)
    path = tmp_path / "video.mp4"
    frames = iio.imread(path, index=None)
    assert frames.shape[1:] == (240, 320, 3)
    assert len(frames) == int(sc.params.duration_s * 10) + 1
    for frame in frames[::30]:
        assert frame.std() > 10, "blank frame"
    # t = 1 s and 1.5 s: still at home (the first target is home); t = 5 s: rising towards [0, 0, 3].
    moved = np.abs(frames[10].astype(int) - frames[50].astype(int)).mean()
    still = np.abs(frames[10].astype(int) - frames[15].astype(int)).mean()
    assert moved > 5 * max(still, 0.1)
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                           capture_output=True, text=True)
    assert "Video: h264" in probe.stderr
