"""Evaluates a TRPO concept checkpoint in its own task, without exploration.

  python -m launch.evaluate_concept --concept stack --checkpoint runs/stack-0/best.npz \
      --episodes 100 --seed 0 [--json PATH] [--set KEY=VALUE ...]

Prints the success rate and the outcome of every episode by kind (success, each failure terminal,
time limit).
"""

import argparse
import functools

from agents.trpo import agent as trpo_agent
from launch import common
from launch import train_concept
import tasks


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=train_concept.TRAINABLE, required=True)
    parser.add_argument('--checkpoint', required=True)
    parser.add_argument('--episodes', type=int, default=100)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--json', default=None)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a field of the task config (repeatable), as in training')
    args = parser.parse_args(argv)
    try:
        overrides = common.parse_overrides(args.set)
        tasks.make_config(args.concept, **overrides)
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        parser.error(str(e))
    agent = trpo_agent.TRPO.from_checkpoint(
        args.checkpoint, functools.partial(tasks.load, args.concept, **overrides), num_workers=0)
    try:
        rate, mean_return, outcomes = train_concept.evaluate_policy(
            agent.actor(deterministic=True), args.concept, args.seed, args.episodes, overrides)
        steps = agent.num_steps
    finally:
        agent.close()
    result = dict(concept=args.concept, checkpoint=args.checkpoint, trained_steps=steps,
                  overrides=overrides, episodes=args.episodes, seed=args.seed, success_rate=rate, mean_return=mean_return,
                  outcomes=outcomes)
    print(f'{args.concept}: {100 * rate:.1f}% of {args.episodes} episodes succeeded '
          f'(checkpoint after {steps} steps); outcomes {outcomes}; mean return {mean_return:.2f}')
    if args.json:
        common.write_json_atomically(args.json, result)
    return result


if __name__ == '__main__':
    main()
