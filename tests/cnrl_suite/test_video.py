"""Episode videos: one annotated frame per rendered step, as GIF or MP4."""

import imageio.v2 as imageio
import numpy as np
import pytest

from cnrl_suite import library
from cnrl_suite import video


@pytest.mark.filterwarnings('ignore:os.fork')  # Reading it back runs ffmpeg: fork and exec.
def test_an_mp4_holds_a_frame_for_every_rendered_step(tmp_path):
    out = str(tmp_path / 'episode.mp4')
    summary = video.render_episode(library.build('multilevel', 'scripted'), seed=1, out=out, every=10,
                                   height=96, width=128)
    frames = imageio.mimread(out)
    assert len(frames) == -(-summary.env_steps // 10)
    assert frames[0].shape == (96, 128, 3)


def test_a_video_needs_frames_and_a_known_format(tmp_path):
    empty = video.EpisodeVideo(environment=None)
    with pytest.raises(ValueError, match='no frames to save'):
        empty.save(str(tmp_path / 'x.gif'))
    empty.frames.append(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match=r"a video is a .gif or an .mp4 file, got '.*x.avi'"):
        empty.save(str(tmp_path / 'x.avi'))
    with pytest.raises(ValueError, match='must be positive'):
        video.EpisodeVideo(environment=None, every=0)
