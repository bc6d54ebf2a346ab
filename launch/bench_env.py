"""Benchmarks each task's environment against the raw MuJoCo ceiling of the same model.

  python -m launch.bench_env [--tasks orient,lift,stack,grasp_and_stack] [--steps 3000] [--rounds 3]
  python -m launch.bench_env --profile [--tasks ...] [--steps 3000]

For each task it prints env steps/s with uniformly random actions, resets included at the episode
lengths the task's own terminals give; the mean reset time; the ratio of steps/s to the raw ceiling
(bare `mujoco.mj_step` replaying the same starts and controls); and the ratio to dm_control's
`manipulation.load('stack_2_bricks_features')` with the same loop (`cnrl_suite.benchmark`). Rounds
alternate and report medians: only the ratios measured side by side in one run mean much. A second
table splits a step's microseconds into the physics call (timed inside the loop), the resets and the
rest, beside the ceiling's, and gives the bound: the ratio with all but the physics call and the resets
free.

With `--profile` it prints instead where each task's step goes (`cnrl_suite.step_profile`): the
physics call, composer's hooks, the action, the world snapshot, features, terminals, reward, the
observation dict, the rest of `step` and the resets, in microseconds per control step and shares, and
the shipped policy's forward pass beside them.
"""

import argparse

from cnrl_suite import benchmark
from cnrl_suite import step_profile
from launch import common
import tasks


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--tasks', default=','.join(tasks.TASKS))
    parser.add_argument('--steps', type=common.count, default=3000, help='control steps per measurement')
    parser.add_argument('--rounds', type=common.count, default=3, help='alternating measurement rounds')
    parser.add_argument('--no-dm-control', action='store_true', help='skip the dm_control reference')
    parser.add_argument('--profile', action='store_true', help="print where each task's step time goes")
    parser.add_argument('--json', default=None, type=common.output_file, help='also write the results to this JSON file')
    args = parser.parse_args(argv)
    names = [n for n in args.tasks.split(',') if n]
    if args.profile:
        return _profile(parser, names, args.steps, args.json)
    try:
        figures = benchmark.benchmark_tasks(names, args.steps, args.rounds,
                                            dm_control_reference=not args.no_dm_control)
    except ValueError as e:
        parser.error(str(e))
    print(benchmark.format_table(figures))
    if args.json:
        common.write_json(args.json, figures)
    return figures


def _profile(parser, names, steps, json_path):
    try:
        profiles = {name: step_profile.profile_task(name, steps) for name in names}
    except ValueError as e:
        parser.error(str(e))
    print(step_profile.format_profiles(profiles))
    if json_path:
        common.write_json(json_path, profiles)
    return profiles


if __name__ == '__main__':
    main()
