"""Training runs over seeds, summarized: the selector curve with its 95% band and the concepts' curves.

`launch.plot_selector`, `launch.plot_concepts` and `launch.sweep` draw and print these.

Selectors: each run's evaluations (success rate and mean return every 50 training episodes) are held
between evaluation points on a common grid of training transitions; the band is the t-interval of the
mean over seeds. Concepts: each run's per-update mean training episode return is interpolated onto a
common grid of environment steps (past a run's last update it no longer counts), with the min-to-max
band over seeds, beside each run's training evaluations.
"""

import glob
import os
import statistics
from typing import Optional
import warnings

import numpy as np
from scipy import stats

from cnrl_suite.training import runs as runs_lib

SELECTOR_CURVE = 'selector_curve.png'
SELECTOR_SUMMARY = 'summary.json'


def load_selector_runs(patterns):
    """(folder, progress, result) of each finished `train_selector` (or `launch.baselines`) run the glob
    patterns match."""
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


def plot_selector_curve(runs, out: str, label=None, budget: Optional[int] = runs_lib.SELECTOR_BUDGET) -> None:
    """The mean success rate and return over seeds, with their 95% bands, on one grid of transitions,
    and the paper's budget (`budget`, None for no line)."""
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
    if budget is not None:
        axes[0].axvline(budget, color='red', linestyle=':', linewidth=1, label=f"paper's {budget:,}")
    axes[0].legend(loc='lower right')
    selector = runs[0][2].get('selector', 'grasp_and_stack')  # Runs before --selector trained the root.
    figure.suptitle(label or f"{runs[0][2]['network']} network, {selector} selector (DQN)")
    figure.tight_layout()
    figure.savefig(os.path.join(out, SELECTOR_CURVE), dpi=100)
    plt.close(figure)


def summarize_selector_runs(runs) -> dict:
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


def summarize_baseline_runs(runs) -> dict:
    """Per-seed and mean environment steps to 95% success, success rates before training and at the end,
    and wall times of `launch.baselines` runs (as `load_selector_runs` loads them)."""
    per_seed = []
    for _, progress, result in runs:
        first = progress['evaluations'][0]
        per_seed.append(dict(
            seed=result['settings']['seed'], env_steps_to_95=result['env_steps_to_95'],
            untrained_success_rate=first['success_rate'] if first['env_steps'] == 0 else None,
            final_success_rate=result['final_success_rate'], best_success_rate=result['best_success_rate'],
            env_steps=result['env_steps'], decisions=result['decisions'], wall_seconds=result['wall_seconds']))
    reached = [s['env_steps_to_95'] for s in per_seed if s['env_steps_to_95'] is not None]
    settings = runs[0][2]['settings']
    return dict(
        agent=settings['agent'], target=settings['target'], seeds=len(runs), seeds_reaching_95=len(reached),
        mean_env_steps_to_95=statistics.mean(reached) if reached else None, max_env_steps_to_95=max(reached, default=None),
        mean_final_success_rate=statistics.mean(s['final_success_rate'] for s in per_seed),
        mean_wall_seconds=statistics.mean(s['wall_seconds'] for s in per_seed), per_seed=per_seed)


def load_concept_runs(patterns):
    """(folder, progress) of each `train_concept` run with at least one update that the glob patterns match."""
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


def describe_evaluations(summary) -> str:
    """`evaluation_summary` in words, as `launch.plot_concepts` prints it."""
    first = summary['first_95_env_steps']
    text = (f'first 95% at {first:,}' if first is not None else 'never 95%') + (
        f', best {summary["best_success_rate"]:.2f} at {summary["best_env_steps"]:,}')
    if summary['late_evaluations']:
        to = '' if summary['mean_to'] is None else f' to {summary["mean_to"]:,}'
        count = summary['late_evaluations']
        text += (f', mean {summary["late_mean_success_rate"]:.3f} over the {count} '
                 f'evaluation{"s" if count > 1 else ""} from {summary["mean_from"]:,}{to}')
    return text


def describe_concept_runs(runs, mean_from: Optional[int] = None, mean_to: Optional[int] = None):
    """A line per run with evaluations: its folder and `describe_evaluations` of its training evaluations,
    the late mean from `mean_from` samples (default: 70% of the longest run) to `mean_to`."""
    last = max(p['updates'][-1]['env_steps'] for _, p in runs)
    mean_from = int(0.7 * last) if mean_from is None else mean_from
    return [f'{directory}: {describe_evaluations(evaluation_summary(progress["evaluations"], mean_from, mean_to))}'
            for directory, progress in runs if progress['evaluations']]


def plot_concept_curves(runs, out: str, label=None) -> None:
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
