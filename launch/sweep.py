"""Runs a training launcher over seeds as Ray tasks, resuming a killed sweep, then summarizes the seeds.

  python -m launch.sweep --seeds 0-9 --out runs/grasp-sweep -- train_selector --network multilevel \
      --concepts learned --selector grasp --max-env-steps 22000
  python -m launch.sweep --seeds 0-2 --out runs/lift-sweep --cpus-per-seed 1 -- train_concept \
      --concept lift --steps 1000000
  python -m launch.sweep --seeds 0-9 --cpus-per-seed 2 --out runs/sb3-dqn-root -- baselines --agent dqn \
      --selector root --steps 22000 --eval-every 5000 --eval-episodes 10

Seed S runs the launcher's flags with `--seed S --out OUT/seed-S` in a Ray task of `--cpus-per-seed`
CPUs (default 1; a `train_concept` seed without `--workers` steps its environments with as many), its
output in `OUT/seed-S/log.txt`. Started again, the sweep skips the seeds that finished (their
`result.json`) and the others resume from their checkpoints. At the end the finished seeds are
summarized as `launch.plot_selector` (`OUT/selector_curve.png`, `OUT/summary.json`) or
`launch.plot_concepts` (`OUT/concept_curve.png`) does, and `launch.baselines --agent` seeds as selectors
are, with wall times (`OUT/summary.json`, `OUT/selector_curve.png`); `OUT/sweep.json` says which seeds
ran, which had finished before and which failed (the sweep then exits with status 1). `--ray-address`
joins a cluster (default: a running local Ray instance, else a new one on this machine).
"""

import argparse
import json
import os
import statistics
import sys

from cnrl_suite import library
from cnrl_suite import seed_summaries
from cnrl_suite import sweep
from cnrl_suite.training import runs as runs_lib
from launch import common


def _seeds(text):
    try:
        return sweep.parse_seeds(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _summarize(result, out: str) -> str:
    """Draws the finished seeds as the plotting launcher does; returns what to print."""
    folders = [sweep.seed_folder(os.path.abspath(out), s) for s in result.finished]
    if result.launcher in ('train_selector', 'baselines'):
        runs = seed_summaries.load_selector_runs(folders)
        if result.launcher == 'baselines':
            settings = runs[0][2]['settings']
            seed_summaries.plot_selector_curve(
                runs, out, label=f"{settings['agent']} on {settings['target']} (Stable-Baselines3 defaults)",
                budget=runs_lib.SELECTOR_BUDGET if settings['target'] in (library.ROOT, library.GRASP) else None)
            summary = seed_summaries.summarize_baseline_runs(runs)
        else:
            seed_summaries.plot_selector_curve(runs, out)
            summary = seed_summaries.summarize_selector_runs(runs)
        common.write_json(os.path.join(out, seed_summaries.SELECTOR_SUMMARY), summary)
        return (json.dumps({k: v for k, v in summary.items() if k != 'per_seed'}, indent=2)
                + f'\nwrote {os.path.join(out, seed_summaries.SELECTOR_CURVE)} and {seed_summaries.SELECTOR_SUMMARY}\n')
    runs = seed_summaries.load_concept_runs(folders)
    figure = os.path.join(out, 'concept_curve.png')
    seed_summaries.plot_concept_curves(runs, figure)
    lines = seed_summaries.describe_concept_runs(runs)
    to_95 = {s: runs_lib.read_json(os.path.join(f, runs_lib.RESULT_FILE))['env_steps_to_95']
             for s, f in zip(result.finished, folders)}
    reached = [v for v in to_95.values() if v is not None]
    lines.append(f'samples to 95% by seed: {to_95}'
                 + (f'; mean {statistics.mean(reached):,.0f} over {len(reached)}' if reached else ''))
    lines.append(f'wrote {figure} ({len(runs)} runs)')
    return '\n'.join(lines) + '\n'


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    own, sep, rest = (argv[:argv.index('--')], '--', argv[argv.index('--') + 1:]) if '--' in argv else (argv, '', [])
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                     usage='%(prog)s --seeds A-B --out OUT [options] -- LAUNCHER FLAGS...')
    parser.add_argument('--seeds', type=_seeds, required=True, help="'0-9', or seeds and ranges: '0,3,5-7'")
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--cpus-per-seed', type=common.count, default=1)
    parser.add_argument('--ray-address', default=None, metavar='auto|HOST:PORT')
    args = parser.parse_args(own)
    if not sep or not rest:
        parser.error(f'name the launcher after --: one of {sweep.LAUNCHERS}')
    launcher, flags = rest[0], rest[1:]
    try:
        result = sweep.run_sweep(launcher, flags, args.seeds, args.out, args.cpus_per_seed, args.ray_address)
    except ValueError as e:
        parser.error(str(e))
    if result.finished:
        print(_summarize(result, args.out), end='')
    print(f'{len(result.finished)} of {len(result.seeds)} seeds finished ({len(result.already_finished)} before '
          f'this run); wrote {os.path.join(args.out, sweep.SUMMARY_FILE)}')
    if result.failed:
        for seed, error in result.failed.items():
            print(f'seed {seed} failed: {error.strip().splitlines()[-1]} (see '
                  f'{os.path.join(sweep.seed_folder(args.out, seed), sweep.LOG_FILE)})')
        sys.exit(1)
    return result


if __name__ == '__main__':
    main()
