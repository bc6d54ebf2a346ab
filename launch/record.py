"""Records concept-network episodes to a rerun timeline.

  python -m launch.record --network multilevel --concepts scripted --seed 0 --out episode.rrd
  python -m launch.record ... --spawn        # also open the rerun viewer
  python -m launch.record ... --serve        # also serve the recording over gRPC
  python -m launch.record ... --selector-checkpoint runs/selector/dqn.npz   # a trained root selector
  python -m launch.record ... --seed 2000 --episode 140   # episode 140 of an evaluation run at seed 2000

Each environment step is on the `step` and `sim_time` timelines with the active concept path at every
level, each concept's activation, every selector's decisions with scores and masks, rewards,
terminations and reasons, and the 3D scene; scrub it in the viewer to see which concept moved the arm.

`--episode K` records from the K-th episode (counting from 0) of a run at `--seed`: the ones before it
run unrecorded, so that, with the same network flags, it is the episode `launch.evaluate` lists as
failed at index K (its JSON's `failed_episodes`).
"""

import argparse
import os

from agents import checkpointing
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import timeline
from launch import evaluate
import tasks


def record(network_name, concept_source, seed, out, episodes=1, spawn=False, serve=False,
           policies=None, invalid_child='mask', first_episode=0, regions='deployment'):
    """Runs `episodes` episodes into `out`, after `first_episode` unrecorded ones; returns the loop (its
    trace is the last episode's) and the recorded episodes' summaries.

    `policies`: `library.build` keyword arguments for trained selectors (`evaluate.selector_policies`).
    """
    if first_episode < 0:
        raise ValueError(f'first_episode must be 0 or more, got {first_episode}')
    network = library.build(network_name, concept_source, invalid_child=invalid_child, regions=regions,
                            **(policies or {}))
    environment = tasks.load('grasp_and_stack', seed=seed)
    loop = hierarchy.HierarchicalLoop(network, environment, keep_trace=False)
    for _ in range(first_episode):
        loop.run_episode()  # Each reset draws the next start from the seeded task: skip to the one asked.
    logger = timeline.RerunTimeline(network, environment, path=out, spawn=spawn, serve=serve,
                                    recording_name=f'{network_name}-{concept_source}-seed{seed}')
    loop.logger, loop.keep_trace = logger, True
    summaries = [loop.run_episode() for _ in range(episodes)]
    logger.close()
    return loop, summaries


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--network', choices=library.NETWORKS, default='multilevel')
    parser.add_argument('--concepts', choices=library.CONCEPT_SOURCES, default='scripted')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--episodes', type=int, default=1)
    parser.add_argument('--episode', type=int, default=0,
                        help='the first episode to record, counting from 0 (those before it run unrecorded)')
    parser.add_argument('--invalid-child', choices=('mask', 'noop'), default='mask')
    evaluate.add_regions_argument(parser)
    parser.add_argument('--out', required=True, help='the .rrd file to write')
    parser.add_argument('--spawn', action='store_true', help='also spawn the rerun viewer')
    parser.add_argument('--serve', action='store_true', help='also serve the recording over gRPC')
    evaluate.add_checkpoint_arguments(parser)
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        parser.error('--episodes must be positive')
    if args.episode < 0:
        parser.error('--episode must be 0 or more')
    try:
        policies = evaluate.selector_policies(evaluate.checkpoints_from_arguments(args), args.network,
                                              args.concepts, args.invalid_child)
    except (ValueError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    directory = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(directory, exist_ok=True)
    _, summaries = record(args.network, args.concepts, args.seed, args.out, args.episodes, args.spawn,
                          args.serve, policies, args.invalid_child, args.episode, args.regions)
    for i, summary in enumerate(summaries, start=args.episode):
        print(f'episode {i}: {summary.outcome.value} in {summary.env_steps} steps, '
              f'activations {summary.activations}')
    print(f'recording: {args.out} (open with `rerun {args.out}`)')


if __name__ == '__main__':
    main()
