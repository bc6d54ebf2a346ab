"""Where a control concept starts in a concept network, against where its own task starts it.

  python -m launch.handoffs --concept stack --network multilevel --concepts learned \
      --episodes 300 --seed 2000 [--task-episodes 200] [--set KEY=VALUE ...] [--grip firm] [--json PATH] \
      [--save-starts FILE.npz [--save-at-step K]] [--selector-checkpoint DQN.npz] [--grasp-checkpoint DQN.npz]

A concept trained in its own task only works in a network if the task's starts cover the states the
network hands it. This runs the network's episodes and records the world at every activation of
`--concept`, with how that activation ended, and resets the concept's task (its config changed by
`--set`) `--task-episodes` times. It prints percentiles of each start measure for the task's starts
and for the network's, split by whether the activation succeeded, and for the failed ones also at
their end. The measures: the arm's joint speed, the hand's tilt from pointing down, the prism's centre
in the pinch frame and its turn about the finger line, and the concept's own errors where its
definition has them (Orient's and Stack's distance, theta_xy and theta_z).

For `--concept staging_1` or `staging_2`, classical concepts with no task of their own, only the
network's activations are measured, split by how they ended: e.g. where the prism sits in the hand
when Staging-2 drops it, against when it carries it.

`--save-starts` also writes the full physics state at every activation's start, which a task replays
as its starts (Lift's and Stack's `--set "recorded_starts='FILE'"`): the concept then trains on the states the network
really hands it; with `--save-at-step K`, the state at the K-th step of every activation still running
then, the states in which the concept was slow (a Stack still short of stacking after 25 of its 50
steps), to train it on more of them. `--selector-checkpoint` and `--grasp-checkpoint` run the network with trained
selectors, as `launch.evaluate` does, since a trained root hands over in other states than its rule.
"""

import argparse
import os
import sys

import numpy as np

from agents import checkpointing
from cnrl_suite import handoffs
from cnrl_suite import learned
from cnrl_suite import library
from launch import common
import tasks
from tasks.shared import recorded_starts


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=learned.CONTROL_CONCEPTS + library.STAGING_CONCEPTS, required=True)
    common.add_network_arguments(parser, concepts_default='learned')
    parser.add_argument('--episodes', type=common.count, default=300, help='network episodes')
    parser.add_argument('--task-episodes', type=common.count, default=200, help="resets of the concept's task")
    parser.add_argument('--seed', type=common.seed, default=2000)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help="override a field of the concept's task config (repeatable)")
    common.add_grip_argument(parser)
    common.add_checkpoint_arguments(parser)
    parser.add_argument('--json', default=None, type=common.output_file)
    parser.add_argument('--save-starts', default=None, type=common.output_file, metavar='FILE.npz',
                        help="write the physics state at each of the network's activations of --concept")
    parser.add_argument('--save-at-step', type=common.non_negative, default=0, metavar='K',
                        help='with --save-starts, the state at the K-th step of each activation still running '
                             'then, instead of at its start (0)')
    return parser


def _print_tables(args, result) -> None:
    print(f'{args.network} network over {args.concepts} concepts: {result["network_successes"]}/'
          f'{args.episodes} episodes succeeded; {result["activations"]} {args.concept} activations ended '
          f'{result["activation_endings"]}')
    tables = [('network, activation succeeded', 'network_succeeded', 'succeeded_starts'),
              ('network, activation failed', 'network_failed', 'failed_starts'),
              ('network, activation failed, at its end', 'network_failed_at_end', 'failed_starts')]
    if args.concept in tasks.TASKS:
        tables.insert(0, (f'{args.concept} task', 'task', 'task_starts'))
    for title, key, count in tables:
        print(f'{title} ({result[count]} starts): percentiles {list(handoffs.PERCENTILES)}')
        for measure, values in result[key].items():
            print(f'  {measure:18s}' + ''.join(f'{v:9.3f}' for v in values))


def _save_starts(parser, args, argv, recorder, result) -> None:
    if not recorder.physics_states:
        reached = f'ran {args.save_at_step} steps' if args.save_at_step else 'started'
        parser.error(f'{args.concept} never {reached} in {args.episodes} episodes: no start states to save')
    command = common.command_line('handoffs', argv)
    arrays = recorded_starts.to_arrays(recorder.physics_states, command, result.get('concept_weights'))
    os.makedirs(os.path.dirname(os.path.abspath(args.save_starts)), exist_ok=True)
    checkpointing.write_atomically(args.save_starts, lambda f: np.savez(f, **arrays))
    when = f'at step {args.save_at_step} of its activations' if args.save_at_step else 'start states'
    print(f'wrote {len(recorder.physics_states)} {args.concept} {when} to {args.save_starts}')


def main(argv=None):
    parser = _parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    try:
        if args.save_at_step and not args.save_starts:
            raise ValueError('--save-at-step says when --save-starts saves the states: give --save-starts too')
        overrides = common.parse_overrides(args.set)
        if args.concept in tasks.TASKS:
            tasks.make_config(args.concept, **overrides)
        elif overrides:
            raise ValueError(f'{args.concept} is classical and has no task: --set changes the config of a '
                             f"concept's task ({', '.join(learned.CONTROL_CONCEPTS)})")
        policies = learned.dqn_selector_policies(common.checkpoints_from_arguments(args), args.network,
                                                 args.concepts, 'mask')
        network = library.build(args.network, args.concepts, grip=args.grip, **policies)
        compared, recorder = handoffs.compare(args.concept, network, args.episodes, args.seed,
                                              args.task_episodes, overrides, args.save_at_step)
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    result = dict(concept=args.concept, network=args.network, concepts=args.concepts, grip=args.grip,
                  **common.policy_summary(args), episodes=args.episodes, seed=args.seed,
                  task_overrides=overrides, **compared)
    _print_tables(args, result)
    if args.json:
        common.write_json(args.json, result)
        print(f'wrote {args.json}')
    if args.save_starts:
        _save_starts(parser, args, argv, recorder, result)
    return result


if __name__ == '__main__':
    main()
