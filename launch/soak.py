"""Soaks every task (and the two-level network) in seeded episodes, checking every step.

  python -m launch.soak --episodes N --policy {random,scripted,learned} [--seed S] [--json FILE]

Counts, per task, exceptions, NaN or inf in observations or rewards, rewards outside the task's
bounds, episodes after which MuJoCo's warning counters are not zero, episodes past their step limit,
and start states drawn again because their IK missed (`cnrl_suite.soak`). With the scripted or
learned policy the concepts act in their own tasks and in the network on the full task. Exits with
status 1 if any problem was counted (redrawn starts are part of the start distribution, not one).
"""

import argparse
import dataclasses
import sys

from cnrl_suite import soak
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--episodes', type=common.count, required=True, help='episodes per task')
    parser.add_argument('--policy', choices=soak.POLICIES, required=True)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file)
    args = parser.parse_args(argv)
    results = soak.soak(args.policy, args.episodes, args.seed)
    print(soak.format_table(results))
    problems = soak.total_problems(results)
    print(f'{problems} problems in {sum(c.episodes for c in results.values()):,} episodes '
          f'({args.policy} policy, --seed {args.seed})')
    if args.json:
        common.write_json(args.json, {name: dataclasses.asdict(c) for name, c in results.items()})
    if problems:
        sys.exit(1)
    return results


if __name__ == '__main__':
    main()
