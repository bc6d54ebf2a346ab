"""Measures what recording an episode costs against the network's loop alone, side by side in one run.

  python -m launch.bench_recording [--concepts learned] [--episodes 3] [--rounds 3] [--seed 0]

The same episodes run with nothing recorded, with a rerun timeline, with the timeline and the front
camera's image at every step (`launch.record --camera front`, what the main job records), with a video,
and with the timeline, camera and video together; it prints the median milliseconds per environment
step and the ratio to the loop alone (`cnrl_suite.recording_cost`).
"""

import argparse

from cnrl_suite import library
from cnrl_suite import recording_cost
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--network', choices=('flat', 'multilevel'), default='multilevel')
    parser.add_argument('--concepts', choices=('scripted', 'learned', 'mixed'), default='learned')
    parser.add_argument('--episodes', type=common.count, default=3, help='episodes per measurement')
    parser.add_argument('--rounds', type=common.count, default=3, help='alternating measurement rounds')
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file, help='also write the results here')
    args = parser.parse_args(argv)
    figures = recording_cost.measure(library.build(args.network, args.concepts), args.seed, args.episodes,
                                     args.rounds)
    print(recording_cost.format_table(figures))
    if args.json:
        common.write_json(args.json, figures)
    return figures


if __name__ == '__main__':
    main()
