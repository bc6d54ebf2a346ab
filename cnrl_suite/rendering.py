"""Rendered frames of the tasks, offscreen.

Rendering needs no display: on headless Linux `tasks` sets MUJOCO_GL=egl (Mesa's software EGL) unless
the environment says otherwise.
"""

import os

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top

import tasks  # pylint: disable=g-import-not-at-top

CAMERAS = ('front', 'side')
HEIGHT, WIDTH = 480, 640


def render_start_frames(out_dir: str, seed: int = 0):
    """Renders each task's first observation from each camera into `out_dir`; returns the PNG paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name in tasks.TASKS:
        env = tasks.load(name, seed=seed)
        env.reset()
        for camera in CAMERAS:
            pixels = env.physics.render(height=HEIGHT, width=WIDTH, camera_id=camera)
            path = os.path.join(out_dir, f'{name}_{camera}.png')
            plt.imsave(path, pixels)
            paths.append(path)
        env.close()
    return paths
