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
import glob
import os
from typing import Optional
import warnings

import numpy as np

from cnrl_suite.training import runs as runs_lib
from launch import common


def load_runs(patterns):
    runs = []
    for pattern in patterns:
        for directory in sorted(glob.glob(pattern)):
            path = os.path.join(directory, 'progress.json')
            if os.path.exists(path):
                progress = runs_lib.read_json(path)
                if progress.get('updates'):
                    runs.append((directory, progress))
    return runs


def on_grid(steps, values, grid):
    """`values` at `steps` interpolated onto `grid`; nan outside the run's range."""
    steps, values = np.asarray(steps, np.float64), np.asarray(values, np.float64)
    keep = ~np.isnan(values)
    inside = (grid >= steps[keep][0]) & (grid <= steps[keep][-1])
    return np.where(inside, np.interp(grid, steps[keep], values[keep]), np.nan)


def evaluation_summary(evaluations, mean_from: int, mean_to: Optional[int] = None) -> dict:
    """The first training evaluation at 95% or more, the best, and the mean rate over
    [`mean_from`, `mean_to`] samples (to the end if None)."""
    first = runs_lib.first_evaluation_reaching(evaluations, runs_lib.SUCCESS_TARGET)
    best = max(evaluations, key=lambda e: e['success_rate'])  # The first of equals, as best.npz keeps.
    late = [e['success_rate'] for e in evaluations
            if e['env_steps'] >= mean_from and (mean_to is None or e['env_steps'] <= mean_to)]
    return dict(first_95_env_steps=None if first is None else first['env_steps'],
                best_success_rate=best['success_rate'], best_env_steps=best['env_steps'],
                mean_from=mean_from, mean_to=mean_to, late_evaluations=len(late),
                late_mean_success_rate=float(np.mean(late)) if late else None)


def _describe(summary) -> str:
    first = summary['first_95_env_steps']
    text = (f'first 95% at {first:,}' if first is not None else 'never 95%') + (
        f', best {summary["best_success_rate"]:.2f} at {summary["best_env_steps"]:,}')
    if summary['late_evaluations']:
        to = '' if summary['mean_to'] is None else f' to {summary["mean_to"]:,}'
        count = summary['late_evaluations']
        text += (f', mean {summary["late_mean_success_rate"]:.3f} over the {count} '
                 f'evaluation{"s" if count > 1 else ""} from {summary["mean_from"]:,}{to}')
    return text


def _plot(runs, out: str, label) -> None:
    """Mean training return with its min-to-max band, and each seed's evaluation success rate."""
    last = max(p['updates'][-1]['env_steps'] for _, p in runs)
    grid = np.linspace(0, last, 300)
    returns = np.array([on_grid([u['env_steps'] for u in p['updates']],
                                [u['mean_episode_return'] for u in p['updates']], grid) for _, p in runs])
    import matplotlib  # pylint: disable=g-import-not-at-top
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    with warnings.catch_warnings():  # Grid points past every run's end are nan, as intended.
        warnings.simplefilter('ignore', RuntimeWarning)
        mean = np.nanmean(returns, axis=0)
        low, high = np.nanmin(returns, axis=0), np.nanmax(returns, axis=0)
    axes[0].plot(grid, mean, label=f'mean of {len(runs)} seeds')
    axes[0].fill_between(grid, low, high, alpha=0.3, label='min to max')
    axes[0].set_ylabel('mean training episode return')
    for directory, progress in runs:
        evaluations = progress['evaluations']
        axes[1].plot([e['env_steps'] for e in evaluations], [e['success_rate'] for e in evaluations],
                     marker='.', label=f'seed {progress["settings"]["seed"]}')
    axes[1].axhline(0.95, color='gray', linestyle='--', linewidth=1)
    axes[1].set_ylabel('training evaluation success rate')
    for axis in axes:
        axis.set_xlabel('environment steps (samples)')
        axis.grid(alpha=0.3)
        axis.legend(loc='lower right')
    figure.suptitle(label or f'TRPO {runs[0][1]["settings"]["concept"]}')
    figure.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    figure.savefig(out, dpi=100)
    plt.close(figure)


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
    runs = load_runs(args.runs)
    if not runs:
        parser.error(f'no train_concept runs in {args.runs}')
    last = max(p['updates'][-1]['env_steps'] for _, p in runs)
    mean_from = int(0.7 * last) if args.mean_from is None else args.mean_from
    for directory, progress in runs:
        if progress['evaluations']:
            summary = evaluation_summary(progress['evaluations'], mean_from, args.mean_to)
            print(f'{directory}: {_describe(summary)}')
    _plot(runs, args.out, args.label)
    print(f'wrote {args.out} ({len(runs)} runs)')


if __name__ == '__main__':
    main()
