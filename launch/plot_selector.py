"""Aggregates `train_selector` runs over seeds: a mean curve with a 95% confidence band, and a summary.

  python -m launch.plot_selector --runs runs/selector/multilevel/seed-* --out runs/selector/multilevel

Each run's evaluations (success rate and mean return every 50 training episodes) are held between
evaluation points on a common grid of training transitions; the band is the t-interval of the mean
over seeds. Writes `OUT/selector_curve.png` and `OUT/summary.json` (per-seed and mean transitions and
decisions to 95% success, final success rates).
"""

import argparse
import json
import os

from cnrl_suite import seed_summaries
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', nargs='+', required=True, help='run directories or glob patterns')
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--label', default=None)
    args = parser.parse_args(argv)
    runs = seed_summaries.load_selector_runs(args.runs)
    if not runs:
        parser.error(f'no finished train_selector runs in {args.runs}')
    os.makedirs(args.out, exist_ok=True)
    seed_summaries.plot_selector_curve(runs, args.out, args.label)
    summary = seed_summaries.summarize_selector_runs(runs)
    common.write_json(os.path.join(args.out, seed_summaries.SELECTOR_SUMMARY), summary)
    print(json.dumps({k: v for k, v in summary.items() if k != 'per_seed'}, indent=2))
    print(f'wrote {os.path.join(args.out, "selector_curve.png")} and summary.json')


if __name__ == '__main__':
    main()
