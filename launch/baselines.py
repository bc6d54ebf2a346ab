"""Reference figures for each task: its specs, and the success rates of random, scripted and learned policies.

  python -m launch.baselines [--episodes 100] [--seed 0] [--json PATH]

For each task it prints the observation's keys with their shapes and the action's shape and bounds,
then a table of success rates over `--episodes` episodes at `--seed`: uniform random actions, the
IK-scripted controllers and the shipped learned policies, each in the concept's own task (the shipped
Stack on the task's own starts, not the recorded hand-offs it trained on half the time); for
`grasp_and_stack` the scripted and learned concepts run in the two-level network with its fixed rules
(`cnrl_suite.baselines`).
"""

import argparse

from cnrl_suite import baselines
from launch import common
import tasks


def _specs(name: str) -> dict:
    environment = tasks.load(name, seed=0)
    action = environment.action_spec()
    specs = dict(observation={key: list(spec.shape) for key, spec in environment.observation_spec().items()},
                 action=dict(shape=list(action.shape), minimum=action.minimum.round(3).tolist(),
                             maximum=action.maximum.round(3).tolist()))
    environment.close()
    return specs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--episodes', type=common.count, default=100)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file)
    args = parser.parse_args(argv)
    specs = {name: _specs(name) for name in tasks.TASKS}
    for name, spec in specs.items():
        observation = ', '.join(f'{key} {tuple(shape)}' for key, shape in spec['observation'].items())
        print(f'{name}: observation {observation}; action {tuple(spec["action"]["shape"])} in '
              f'[{spec["action"]["minimum"]}, {spec["action"]["maximum"]}]')
    rates = baselines.success_table(args.episodes, args.seed)
    print(f'\n| task | {" | ".join(baselines.POLICIES)} |\n|---|{"---|" * len(baselines.POLICIES)}')
    for name, row in rates.items():
        print(f'| `{name}` | ' + ' | '.join(f'{100 * row[p]:.0f}%' for p in baselines.POLICIES) + ' |')
    print(f'({args.episodes} episodes each at --seed {args.seed})')
    if args.json:
        common.write_json(args.json, dict(episodes=args.episodes, seed=args.seed, specs=specs,
                                          success_rates=rates))
    return rates


if __name__ == '__main__':
    main()
