"""Renders one concept-network episode to a video, the step and the active concept path on each frame.

  python -m launch.render_episode --network multilevel --concepts learned --seed 0 --out episode.mp4
  python -m launch.render_episode ... --out episode.gif --every 2 --size 320x240   # smaller, for docs
  python -m launch.render_episode ... --seed 2000 --episode 151   # episode 151 of an evaluation at 2000

MuJoCo renders offscreen (MUJOCO_GL=egl, the default here, needs no display). `--episode K` renders the
K-th episode (counting from 0) of a run at `--seed`, as `launch.record` does, so that with `evaluate`'s
flags it is the episode `evaluate` lists as K. An `.mp4` needs imageio-ffmpeg (installed with the
project); a `.gif` only Pillow.
"""

import argparse
import os

from cnrl_suite import video
from launch import common


def _size(text: str):
    width, sep, height = text.partition('x')
    if not sep or not width.isdigit() or not height.isdigit() or not int(width) or not int(height):
        raise argparse.ArgumentTypeError(f'--size takes WIDTHxHEIGHT in pixels, e.g. 320x240; got {text!r}')
    return int(width), int(height)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_deployed_network_arguments(parser, concepts_default='learned')
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--episode', type=common.non_negative, default=0,
                        help='the episode to render, counting from 0 (those before it run unrendered)')
    parser.add_argument('--out', type=common.output_file, required=True, help='the .mp4 or .gif file to write')
    parser.add_argument('--camera', choices=('front', 'side'), default='front')
    parser.add_argument('--size', type=_size, default=(320, 240), help='WIDTHxHEIGHT in pixels')
    parser.add_argument('--every', type=common.count, default=1, help='render every this many steps')
    args = parser.parse_args(argv)
    if os.path.splitext(args.out)[1].lower() not in ('.mp4', '.gif'):
        parser.error(f'--out must be an .mp4 or a .gif file, got {args.out!r}')
    network = common.network_from_arguments(parser, args)
    summary = video.render_episode(network, args.seed, args.out, args.episode, args.camera,
                                   height=args.size[1], width=args.size[0], every=args.every)
    print(f'episode {args.episode}: {summary.outcome.value} in {summary.env_steps} steps, '
          f'activations {summary.activations}')
    print(f'video: {args.out} ({os.path.getsize(args.out) / 1e6:.2f} MB)')


if __name__ == '__main__':
    main()
