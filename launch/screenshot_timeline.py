"""Saves a screenshot of a rerun recording as the viewer shows it, with no display.

  python -m launch.screenshot_timeline outputs/episode.rrd --out outputs/episode.png [--step 60]

rerun's own viewer opens the recording headless, with the recording's layout, at `--step` (the middle
of the `step` timeline by default), and saves what it painted (1920x1080). Without a GPU it renders
with a software Vulkan driver, which the Python packages do not bring: on Debian or Ubuntu,
`apt-get install mesa-vulkan-drivers`. Without it this launcher says so and exits 1.
"""

import argparse
import sys

from cnrl_suite import screenshot
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('recording', type=common.existing_file, help='the .rrd file')
    parser.add_argument('--out', type=common.output_file, required=True, help='the .png file to write')
    parser.add_argument('--step', type=common.non_negative, default=None,
                        help='the step to show (default: the middle of the recording)')
    args = parser.parse_args(argv)
    if not args.out.lower().endswith('.png'):
        parser.error(f'--out must be a .png file, got {args.out!r}')
    try:
        step = screenshot.screenshot(args.recording, args.out, step=args.step)
    except RuntimeError as e:
        print(f'error: {e}', file=sys.stderr)
        sys.exit(1)
    print(f'{args.out}: {args.recording} at step {step}')


if __name__ == '__main__':
    main()
