"""Aggregates `train_selector` runs over seeds: a mean curve with a 95% confidence band, and a summary.

  python -m launch.plot_selector --runs runs/selector/multilevel/seed-* --out runs/selector/multilevel

Each run's evaluations (success rate and mean return every 50 training episodes) are held between
evaluation points on a common grid of training transitions; the band is the t-interval of the mean
over seeds. Writes `OUT/selector_curve.png` and `OUT/summary.json` (per-seed and mean transitions and
decisions to 95% success, final success rates).
"""

import argparse
import glob
import json
import os
import statistics

import numpy as np
from scipy import stats

from cnrl_suite.training import runs as runs_lib
from launch import common


def load_runs(patterns):
    runs = []
    for pattern in patterns:
        for directory in sorted(glob.glob(pattern)):
            progress = os.path.join(directory, 'progress.json')
            result = os.path.join(directory, 'result.json')
            if os.path.exists(progress) and os.path.exists(result):
                runs.append((directory, runs_lib.read_json(progress), runs_lib.read_json(result)))
    return runs


def held(evaluations, key, grid):
    """The latest evaluation's `key` at each grid point (nan before the first evaluation)."""
    steps = np.array([e['env_steps'] for e in evaluations])
    values = np.array([e[key] for e in evaluations], dtype=np.float64)
    index = np.searchsorted(steps, grid, side='right') - 1
    return np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)


def mean_and_band(curves):
    """Mean over seeds and the half-width of its 95% t-interval, per grid point."""
    curves = np.asarray(curves)
    count = np.sum(~np.isnan(curves), axis=0)
    mean = np.nanmean(curves, axis=0)
    std = np.nanstd(curves, axis=0, ddof=1) if len(curves) > 1 else np.zeros_like(mean)
    t = stats.t.ppf(0.975, np.maximum(count - 1, 1))
    return mean, np.where(count > 1, t * std / np.sqrt(np.maximum(count, 1)), 0.0)


def _plot(runs, out: str, label) -> None:
    """The mean success rate and return over seeds, with their 95% bands, on one grid of transitions."""
    first = max(r[1]['evaluations'][0]['env_steps'] for r in runs)  # Every seed has a value from here.
    last = max(r[1]['evaluations'][-1]['env_steps'] for r in runs)
    grid = np.linspace(first, last, 200)
    success = [held(r[1]['evaluations'], 'success_rate', grid) for r in runs]
    returns = [held(r[1]['evaluations'], 'mean_return', grid) for r in runs]
    import matplotlib  # pylint: disable=g-import-not-at-top
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    for axis, curves, name in ((axes[0], success, 'evaluation success rate'),
                               (axes[1], returns, 'evaluation mean return')):
        mean, band = mean_and_band(curves)
        axis.plot(grid, mean, label=f'mean of {len(runs)} seeds')
        axis.fill_between(grid, mean - band, mean + band, alpha=0.3, label='95% confidence band')
        axis.set_xlabel('training transitions')
        axis.set_ylabel(name)
        axis.grid(alpha=0.3)
    axes[0].axhline(0.95, color='gray', linestyle='--', linewidth=1, label='95% success')
    axes[0].axvline(22_000, color='red', linestyle=':', linewidth=1, label="paper's 22,000")
    axes[0].legend(loc='lower right')
    selector = runs[0][2].get('selector', 'grasp_and_stack')  # Runs before --selector trained the root.
    figure.suptitle(label or f"{runs[0][2]['network']} network, {selector} selector (DQN)")
    figure.tight_layout()
    figure.savefig(os.path.join(out, 'selector_curve.png'), dpi=100)
    plt.close(figure)


def summarize(runs) -> dict:
    """Per-seed and mean transitions and decisions to 95% success, and final success rates."""
    per_seed = [dict(seed=r[2]['seed'], env_steps_to_95=r[2]['env_steps_to_95'],
                     decisions_to_95=r[2]['decisions_to_95'], final_success_rate=r[2]['final_success_rate'],
                     env_steps=r[2]['env_steps'], decisions=r[2]['decisions']) for r in runs]
    reached = [s for s in per_seed if s['env_steps_to_95'] is not None]
    return dict(
        network=runs[0][2]['network'], selector=runs[0][2].get('selector', 'grasp_and_stack'),
        concepts=runs[0][2]['concepts'], seeds=len(runs), seeds_reaching_95=len(reached),
        mean_env_steps_to_95=statistics.mean(s['env_steps_to_95'] for s in reached) if reached else None,
        mean_decisions_to_95=statistics.mean(s['decisions_to_95'] for s in reached) if reached else None,
        max_env_steps_to_95=max((s['env_steps_to_95'] for s in reached), default=None),
        mean_final_success_rate=statistics.mean(s['final_success_rate'] for s in per_seed),
        per_seed=per_seed)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', nargs='+', required=True, help='run directories or glob patterns')
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--label', default=None)
    args = parser.parse_args(argv)
    runs = load_runs(args.runs)
    if not runs:
        parser.error(f'no finished train_selector runs in {args.runs}')
    os.makedirs(args.out, exist_ok=True)
    _plot(runs, args.out, args.label)
    summary = summarize(runs)
    common.write_json(os.path.join(args.out, 'summary.json'), summary)
    print(json.dumps({k: v for k, v in summary.items() if k != 'per_seed'}, indent=2))
    print(f'wrote {os.path.join(args.out, "selector_curve.png")} and summary.json')


if __name__ == '__main__':
    main()
