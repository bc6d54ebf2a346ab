"""Clones a scripted concept (Orient, Lift or Stack) into a TRPO policy that `train_concept --init-from`
fine-tunes: a learned concept that starts out acting as the classical controller does.

  python -m launch.clone_concept --concept lift --episodes 500 --seed 0 --out runs/clone-lift \
      --like assets/weights/lift.npz --network-handoffs 1.0

The scripted controller runs `--episodes` episodes of the concept's task (from where the two-level
network hands it over, with `--network-handoffs SHARE`, `--handoff-weights DIR` and
`--handoff-concepts` as in `train_concept`); the policy's mean is fitted to its actions in the
successful ones and the value function to the returns that followed (`agents.bc`). `--like CHECKPOINT`
takes the TRPO config of a trained concept and the task changes it was trained with (the `.json`
beside it, as `launch.ship_weights` writes); `--set KEY=VALUE` and `--trpo KEY=VALUE` change them
further, `--fit KEY=VALUE` the fits (`agents.bc.learning.CloningConfig`). Outputs in OUT:
`demonstrations.npz`, `clone.npz` and `clone.json`, with the clone's success rate in the task beside
the demonstrator's; then

  python -m launch.train_concept --concept lift --init-from runs/clone-lift/clone.npz ...
"""

import argparse
import dataclasses
import os
import sys

from agents import checkpointing
from agents.bc import learning as bc_learning
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import training
from launch import common
from tasks.shared import configs


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=learned.CONTROL_CONCEPTS, required=True)
    parser.add_argument('--episodes', type=common.count, default=500, help="the scripted controller's episodes")
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--like', default=None, type=common.existing_file, metavar='CHECKPOINT',
                        help="a TRPO checkpoint whose config and task changes the clone takes")
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a field of the task config (repeatable)')
    parser.add_argument('--trpo', action='append', default=[], metavar='KEY=VALUE',
                        help='override a TRPOConfig field (repeatable)')
    parser.add_argument('--fit', action='append', default=[], metavar='KEY=VALUE',
                        help='override a field of agents.bc.learning.CloningConfig (repeatable)')
    parser.add_argument('--network-handoffs', type=float, default=0.0, metavar='SHARE',
                        help='share of episodes that start where the network starts the concept (default 0)')
    parser.add_argument('--handoff-weights', default=None, type=common.existing_folder, metavar='DIR')
    parser.add_argument('--handoff-concepts', default='learned', choices=library.CONCEPT_SOURCES)
    parser.add_argument('--eval-episodes', type=common.count, default=100)
    return parser


def _configs(args):
    """The cloning config and the TRPO config of the clone, from the flags."""
    overrides, trpo = {}, trpo_config.TRPOConfig()
    if args.like:
        trpo = trpo_agent.TRPO.checkpoint_config(args.like)
        name = os.path.splitext(os.path.basename(args.like))[0]
        overrides = learned.trained_overrides(os.path.dirname(args.like) or '.', name)
    overrides.update(common.parse_overrides(args.set))
    trpo_overrides = common.parse_overrides(args.trpo, '--trpo')
    configs.with_overrides(trpo_config.TRPOConfig, trpo_overrides)  # Names an unknown field.
    trpo = dataclasses.replace(trpo, **trpo_overrides)
    config = training.ConceptCloningConfig(
        concept=args.concept, episodes=args.episodes, task_overrides=overrides,
        network_handoffs=args.network_handoffs, handoff_weights=args.handoff_weights,
        handoff_concepts=args.handoff_concepts, eval_episodes=args.eval_episodes,
        fit=configs.with_overrides(bc_learning.CloningConfig, common.parse_overrides(args.fit, '--fit')))
    return config, trpo


def main(argv=None):
    parser = _parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    command = common.command_line('clone_concept', argv)
    try:
        config, trpo = _configs(args)
        result = training.clone_concept(config, trpo, args.out, args.seed, command=command)
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    shown = result['demonstrations']
    print(f'{args.concept}: the scripted controller succeeded in {shown["successful_episodes"]} of '
          f'{shown["episodes_run"]} episodes ({shown["steps"]} steps kept); policy mean squared error '
          f'{result["fit"]["policy_mse_before"]:.4f} -> {result["fit"]["policy_mse_after"]:.4f}')
    print(f'the clone: {100 * result["evaluation"]["success_rate"]:.1f}% of {config.eval_episodes} episodes '
          f'succeeded; outcomes {result["evaluation"]["outcomes"]}')
    print(f'outputs: {args.out}/ (demonstrations.npz, clone.npz, clone.json)')
    return result


if __name__ == '__main__':
    main()
