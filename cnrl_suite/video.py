"""A video of a concept network's episode: MuJoCo's rendering of each step, with the active concept on it.

`EpisodeVideo` is a logger for `HierarchicalLoop`, as the rerun timeline is: each environment step it
renders the scene offscreen (MUJOCO_GL=egl needs no display) and writes the step and the active concept
path on the frame. `save` writes a GIF with Pillow, or an MP4 with imageio's ffmpeg.
"""

import os
from typing import List
import warnings

import numpy as np
from PIL import Image
from PIL import ImageDraw
from PIL import ImageFont

from cnrl_suite import hierarchy

CONTROL_SECONDS = 0.05  # One environment step: the tasks' 20 Hz control.
LAST_FRAME_MS = 1500  # A GIF holds its last frame this long before it loops, to show how it ended.


class EpisodeVideo:
    """Frames of the episodes a loop runs, annotated with the step and the active concept path.

    Args:
      environment: the loop's environment, whose physics is rendered.
      camera: a camera of the world (`front` or `side`).
      height, width: the frame's size in pixels.
      every: render every this many steps (a shorter, smaller file; the video plays at real time).
    """

    def __init__(self, environment, camera: str = 'front', height: int = 240, width: int = 320,
                 every: int = 1):
        if every <= 0 or height <= 0 or width <= 0:
            raise ValueError(f'`every`, `height` and `width` must be positive, got {every}, {height}, {width}')
        self._environment = environment
        self._camera, self._height, self._width, self._every = camera, height, width, every
        self._font = ImageFont.load_default(size=max(10, height // 20))
        self.frames: List[np.ndarray] = []

    def write(self, event) -> None:
        if event['kind'] != 'step' or (event['record'].step - 1) % self._every:
            return
        record = event['record']
        pixels = self._environment.physics.render(height=self._height, width=self._width,
                                                  camera_id=self._camera)
        image = Image.fromarray(pixels)
        draw = ImageDraw.Draw(image)
        text = f'step {record.step}  {" / ".join(record.path[1:]) or record.path[0]}'
        box = draw.textbbox((6, 4), text, font=self._font)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(0, 0, 0))
        draw.text((6, 4), text, fill=(255, 255, 255), font=self._font)
        self.frames.append(np.asarray(image))

    def save(self, path: str) -> str:
        """Writes the frames to `path` (`.gif` or `.mp4`), playing at real time; returns `path`."""
        if not self.frames:
            raise ValueError('no frames to save: the loop ran no step with this logger')
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        fps = 1.0 / (CONTROL_SECONDS * self._every)
        extension = os.path.splitext(path)[1].lower()
        if extension == '.gif':
            images = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
                      for f in self.frames]
            durations = [int(round(1000 / fps))] * (len(images) - 1) + [LAST_FRAME_MS]  # Hold the end.
            images[0].save(path, save_all=True, append_images=images[1:], loop=0, duration=durations,
                           optimize=True)
        elif extension == '.mp4':
            try:
                import imageio.v2 as imageio  # pylint: disable=g-import-not-at-top
            except ImportError as e:
                raise ImportError('writing .mp4 needs imageio and imageio-ffmpeg (pip install imageio '
                                  'imageio-ffmpeg), or write a .gif') from e
            with warnings.catch_warnings():  # ffmpeg runs in a subprocess: fork and exec, which JAX's
                warnings.simplefilter('ignore', RuntimeWarning)  # fork warning need not fear.
                imageio.mimsave(path, self.frames, fps=fps, macro_block_size=8)
        else:
            raise ValueError(f'a video is a .gif or an .mp4 file, got {path!r}')
        return path


def render_episode(network, seed: int, out: str, first_episode: int = 0, camera: str = 'front',
                   height: int = 240, width: int = 320, every: int = 1):
    """Runs episode `first_episode` of `network` on the full task seeded with `seed` (the starts before it
    drawn, not run, as `timeline.record_episodes` does) into the video `out`; returns its summary."""
    loop = hierarchy.loop_at_episode(network, seed, first_episode)
    video = EpisodeVideo(loop.environment, camera, height, width, every)
    loop.logger = video
    summary = loop.run_episode()
    video.save(out)
    return summary
