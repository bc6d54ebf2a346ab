"""Measures a selector's DQN training throughput against its environment's own rate.

  python -m launch.bench_selector [--network multilevel] [--concepts learned] [--selector grasp_and_stack] \
      [--grasp-checkpoint CKPT] [--dqn KEY=VALUE ...] [--env-steps 22000] [--rounds 3] \
      [--eval-every 50] [--eval-episodes 10] [--json PATH]

In each of `--rounds` alternating rounds it trains the selector as `launch.train_selector` does (the
same settings, `--env-steps` training transitions, in a scratch folder) and then drives the same
environment, the selector's SMDP over the whole network, with uniformly random choices for as many
steps (`cnrl_suite.selector_rate`). It prints training transitions/s without and with the
evaluations, the random choices' steps/s, their ratio per round and the median, and where the
training's wall time went.
"""

import argparse

from agents import checkpointing
from agents.dqn import config as dqn_config
from cnrl_suite import library
from cnrl_suite import selector_rate
from cnrl_suite import training
from cnrl_suite.training import selector as selector_training
from launch import common
from tasks.shared import configs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_network_arguments(parser, concepts_default='learned')
    parser.add_argument('--selector', default=library.ROOT)
    parser.add_argument('--grasp-checkpoint', default=None, type=common.existing_file)
    parser.add_argument('--dqn', action='append', default=[], metavar='KEY=VALUE',
                        help='override a DQNConfig field (repeatable), as train_selector takes them')
    parser.add_argument('--env-steps', type=common.count, default=22_000, help='training transitions a round')
    parser.add_argument('--rounds', type=common.count, default=3)
    parser.add_argument('--eval-every', type=common.count, default=selector_training.EVAL_EVERY_EPISODES,
                        help="training episodes between evaluations (the paper's 50)")
    parser.add_argument('--eval-episodes', type=common.count, default=selector_training.EVAL_EPISODES)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file)
    args = parser.parse_args(argv)
    try:
        dqn = configs.with_overrides(dqn_config.DQNConfig, common.parse_overrides(args.dqn, '--dqn'))
        config = training.SelectorTrainingConfig(network=args.network, concepts=args.concepts,
                                                 selector=args.selector, max_env_steps=args.env_steps,
                                                 eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                                                 grasp_checkpoint=args.grasp_checkpoint)
        figures = selector_rate.compare(config, dqn, args.rounds, args.seed)
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    print(selector_rate.format_comparison(figures))
    if args.json:
        common.write_json(args.json, figures)
    return figures


if __name__ == '__main__':
    main()
