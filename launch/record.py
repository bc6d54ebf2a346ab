"""Records concept-network episodes to a rerun timeline.

  python -m launch.record --network multilevel --concepts scripted --seed 0 --out episode.rrd
  python -m launch.record ... --spawn        # also open the rerun viewer
  python -m launch.record ... --serve        # also serve the recording over gRPC

Each environment step is on the `step` and `sim_time` timelines with the active concept path at every
level, each concept's activation, every selector's decisions with scores and masks, rewards,
terminations and reasons, and the 3D scene; scrub it in the viewer to see which concept moved the arm.
"""

import argparse
import os

from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import timeline
import tasks


def record(network_name, concept_source, seed, out, episodes=1, spawn=False, serve=False,
           root_policy=None, invalid_child='mask'):
    """Runs `episodes` episodes into `out`; returns the loop (its trace is the last episode's)."""
    kwargs = {} if root_policy is None else {'root_policy': root_policy}
    network = library.build(network_name, concept_source, invalid_child=invalid_child, **kwargs)
    environment = tasks.load('grasp_and_stack', seed=seed)
    logger = timeline.RerunTimeline(network, environment, path=out, spawn=spawn, serve=serve,
                                    recording_name=f'{network_name}-{concept_source}-seed{seed}')
    loop = hierarchy.HierarchicalLoop(network, environment, logger=logger)
    summaries = [loop.run_episode() for _ in range(episodes)]
    logger.close()
    return loop, summaries


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--network', choices=library.NETWORKS, default='multilevel')
    parser.add_argument('--concepts', choices=library.CONCEPT_SOURCES, default='scripted')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--episodes', type=int, default=1)
    parser.add_argument('--out', required=True, help='the .rrd file to write')
    parser.add_argument('--spawn', action='store_true', help='also spawn the rerun viewer')
    parser.add_argument('--serve', action='store_true', help='also serve the recording over gRPC')
    args = parser.parse_args(argv)
    directory = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(directory, exist_ok=True)
    _, summaries = record(args.network, args.concepts, args.seed, args.out, args.episodes, args.spawn,
                          args.serve)
    for i, summary in enumerate(summaries):
        print(f'episode {i}: {summary.outcome.value} in {summary.env_steps} steps, '
              f'activations {summary.activations}')
    print(f'recording: {args.out} (open with `rerun {args.out}`)')


if __name__ == '__main__':
    main()
