"""Evaluates a TRPO concept checkpoint in its own task, without exploration.

  python -m launch.evaluate_concept --concept stack --checkpoint runs/stack-0/best.npz \
      --episodes 100 --seed 0 [--json PATH] [--set KEY=VALUE ...]

Prints the success rate and the outcome of every episode by kind (success, each failure terminal,
time limit).
"""

import argparse

from agents import checkpointing
from cnrl_suite import evaluation
from cnrl_suite.training import concept as concept_training
from launch import common
import tasks


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=concept_training.TRAINABLE, required=True)
    parser.add_argument('--checkpoint', required=True, type=common.existing_file)
    parser.add_argument('--episodes', type=common.count, default=100)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a field of the task config (repeatable), as in training')
    args = parser.parse_args(argv)
    try:
        overrides = common.parse_overrides(args.set)
        tasks.make_config(args.concept, **overrides)
        result = evaluation.evaluate_concept_checkpoint(args.concept, args.checkpoint, args.episodes,
                                                        args.seed, overrides).to_dict()
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    print(f'{args.concept}: {100 * result["success_rate"]:.1f}% of {args.episodes} episodes succeeded '
          f'(checkpoint after {result["trained_steps"]} steps); outcomes {result["outcomes"]}; mean return '
          f'{result["mean_return"]:.2f}')
    if args.json:
        common.write_json(args.json, result)
    return result


if __name__ == '__main__':
    main()
