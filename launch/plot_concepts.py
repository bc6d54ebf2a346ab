"""Plots TRPO concept training over seeds as the paper does: mean episode return against samples, with
the min-to-max band over seeds.

  python -m launch.plot_concepts --runs 'runs/stack-*' --out docs/stack_training.png [--label Stack]

Each `train_concept` run's per-update mean training episode return (`progress.json`) is interpolated
onto a common grid of environment steps; past a run's last update it no longer counts. The evaluation
success rate of each run's training evaluations is drawn beside it, and printed per run: the first
evaluation at 95%, the best, and the mean success rate of the evaluations from `--mean-from` samples
on (a plateau's level, steadier than any one evaluation).
"""

import argparse

from cnrl_suite import seed_summaries
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', nargs='+', required=True, help='run directories or glob patterns')
    parser.add_argument('--out', type=common.output_file, required=True, help='the PNG to write')
    parser.add_argument('--label', default=None)
    parser.add_argument('--mean-from', type=common.non_negative, default=None,
                        help='samples from which to average the training evaluations (default: 70%% of '
                             'the longest run)')
    parser.add_argument('--mean-to', type=common.non_negative, default=None, help='... and up to which (default: the end)')
    args = parser.parse_args(argv)
    runs = seed_summaries.load_concept_runs(args.runs)
    if not runs:
        parser.error(f'no train_concept runs in {args.runs}')
    for line in seed_summaries.describe_concept_runs(runs, args.mean_from, args.mean_to):
        print(line)
    seed_summaries.plot_concept_curves(runs, args.out, args.label)
    print(f'wrote {args.out} ({len(runs)} runs)')


if __name__ == '__main__':
    main()
