"""Saves one rendered frame of each task's start state, from each camera, as PNG files.

  MUJOCO_GL=egl python -m launch.render_frames --out outputs/frames [--seed 0]

Rendering needs no display: MUJOCO_GL=egl (Mesa's software EGL) or osmesa. It is set to egl unless
the environment says otherwise.
"""

import argparse

from cnrl_suite import rendering
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=common.output_folder, default='outputs/frames')
    parser.add_argument('--seed', type=common.seed, default=0)
    args = parser.parse_args(argv)
    for path in rendering.render_start_frames(args.out, args.seed):
        print(path)


if __name__ == '__main__':
    main()
