"""Benchmarks each task's environment against the raw MuJoCo ceiling of the same model.

  python -m launch.bench_env [--tasks orient,lift,stack,grasp_and_stack] [--steps 3000] [--rounds 3]

For each task it prints env steps/s with uniformly random actions, resets included at the episode
lengths the task's own terminals give; the mean reset time; the ratio of steps/s to the raw ceiling
(bare `mujoco.mj_step` replaying the same starts and controls); and the ratio to dm_control's
`manipulation.load('stack_2_bricks_features')` with the same loop (`cnrl_suite.benchmark`). Rounds
alternate and report medians: only the ratios measured side by side in one run mean much.
"""

import argparse

from cnrl_suite import benchmark
from launch import common
import tasks


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--tasks', default=','.join(tasks.TASKS))
    parser.add_argument('--steps', type=common.count, default=3000, help='control steps per measurement')
    parser.add_argument('--rounds', type=common.count, default=3, help='alternating measurement rounds')
    parser.add_argument('--no-dm-control', action='store_true', help='skip the dm_control reference')
    parser.add_argument('--json', default=None, type=common.output_file, help='also write the results to this JSON file')
    args = parser.parse_args(argv)
    try:
        figures = benchmark.benchmark_tasks([n for n in args.tasks.split(',') if n], args.steps, args.rounds,
                                            dm_control_reference=not args.no_dm_control)
    except ValueError as e:
        parser.error(str(e))
    print(benchmark.format_table(figures))
    if args.json:
        common.write_json(args.json, figures)
    return figures


if __name__ == '__main__':
    main()
