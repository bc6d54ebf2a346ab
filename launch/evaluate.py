"""Evaluates a concept network on randomized grasp-and-stack episodes.

  python -m launch.evaluate --network multilevel --concepts scripted --episodes 100 --seed 0 \
      --json runs/eval.json [--selector-checkpoint runs/selector/dqn.npz] \
      [--grasp-checkpoint runs/grasp-selector/dqn.npz]

Prints a summary and writes JSON with `episodes`, `successes`, `success_rate`, `env_steps`, `failures`
(counts by reason), per-concept activation counts and steps, decisions per selector, and
`failed_episodes`: each failure's index in the run, its cause and every activation that ended in it, so
that `python -m launch.record ... --seed S --episode K` can put exactly that episode on a timeline.
Selectors act by their fixed rules unless a `train_selector` DQN checkpoint is given for them (the
root's, and in the multilevel network Grasp's).

`--backend ray --workers N` splits the episodes over N Ray tasks (on the cluster at `--ray-address`);
each episode's start depends only on the seed and its index, so the result is the serial run's.
"""

import argparse

from cnrl_suite import evaluation
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_deployed_network_arguments(parser)
    parser.add_argument('--episodes', type=common.count, default=100)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file)
    parser.add_argument('--workers', type=common.count, default=2,
                        help='with --backend ray, how many Ray tasks share the episodes (default 2)')
    common.add_backend_arguments(parser)
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    network = common.network_from_arguments(parser, args)
    measured = evaluation.evaluate_network(network, args.episodes, args.seed, progress=not args.no_progress,
                                           description=f'evaluate {args.network}', workers=args.workers,
                                           backend=args.backend, ray_address=args.ray_address)
    result = dict(network=args.network, concepts=args.concepts, invalid_child=args.invalid_child,
                  regions=args.regions, grip=args.grip, finger_2=args.finger_2, takeover=args.takeover,
                  **measured.to_dict(), **common.policy_summary(args))
    print(measured.report())
    if args.json:
        common.write_json(args.json, result)
        print(f'wrote {args.json}')
    return result


if __name__ == '__main__':
    main()
