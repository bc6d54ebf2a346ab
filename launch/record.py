"""Records concept-network episodes to a rerun timeline.

  python -m launch.record --network multilevel --concepts scripted --seed 0 --out episode.rrd
  python -m launch.record ... --spawn        # also open the rerun viewer
  python -m launch.record ... --serve        # also serve the recording over gRPC
  python -m launch.record ... --selector-checkpoint runs/selector/dqn.npz   # a trained root selector
  python -m launch.record ... --seed 2000 --episode 41   # episode 41 of an evaluation run at seed 2000
  python -m launch.record ... --camera front   # also the front camera's image at every step

The recording opens with its own layout: the active concept at every level as lanes over time, the 3D
scene (MuJoCo's meshes and the labelled goals), the camera image with `--camera`, a log of decisions
(each child's score, the masked ones marked) and of ends (with the measured quantity behind each, e.g.
"tilt 17.2 degrees > 15 degrees"), each selector's scores and reward, and the joint commands. Rows are on
the `step`, `sim_time` and `episode` timelines; episodes follow one another without overlapping.

`--episode K` records from the K-th episode (counting from 0) of a run at `--seed`: the starts before it
are drawn, not run, so that, with the same network flags, it is the episode `launch.evaluate` lists as
failed at index K (its JSON's `failed_episodes`).
"""

import argparse
import os

from cnrl_suite import timeline
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_deployed_network_arguments(parser)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--episodes', type=common.count, default=1)
    parser.add_argument('--episode', type=common.non_negative, default=0,
                        help='the first episode to record, counting from 0 (those before it run unrecorded)')
    parser.add_argument('--out', type=common.output_file, required=True, help='the .rrd file to write')
    parser.add_argument('--camera', choices=('front', 'side', 'top_down'), default=None,
                        help="also log this camera's rendered image at every step (slower: about 30 ms a step)")
    parser.add_argument('--spawn', action='store_true', help='also spawn the rerun viewer')
    parser.add_argument('--serve', action='store_true', help='also serve the recording over gRPC')
    args = parser.parse_args(argv)
    network = common.network_from_arguments(parser, args)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    _, summaries = timeline.record_episodes(
        network, args.seed, args.out, args.episodes, args.episode, args.spawn, args.serve,
        recording_name=f'{args.network}-{args.concepts}-seed{args.seed}', camera=args.camera)
    for i, summary in enumerate(summaries, start=args.episode):
        print(f'episode {i}: {summary.outcome.value} in {summary.env_steps} steps, '
              f'activations {summary.activations}')
    print(f'recording: {args.out} (open with `rerun {args.out}`)')


if __name__ == '__main__':
    main()
