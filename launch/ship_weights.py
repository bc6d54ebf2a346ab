"""Ships a trained concept: its checkpoint into `assets/weights/` with the provenance beside it.

  python -m launch.ship_weights --run runs/lift-0 [--checkpoint best] [--episodes 100] [--seed 0]

Evaluates the run's checkpoint (`trpo.npz`, the last, or `best.npz`) in the concept's task, with the
config overrides it was trained with, on `--episodes` episodes without exploration, then writes
`<concept>.npz` and `<concept>.json` (the training commands, seed, overrides, samples, wall time, the
samples at which training evaluations first reached 95% and 100%, and this evaluation) into `--dest`.
Concept networks read the overrides back (`cnrl_suite.learned.trained_overrides`), so a shipped concept
runs with the terminals it was trained in. A fine-tuned run (`train_concept --init-from`) also carries
the provenance of the checkpoint it started from (the `.json` beside it, as this launcher writes), and
a run on recorded starts the command that recorded them.
"""

import argparse
import os

from cnrl_suite.training import shipping
from launch import common
from tasks.shared import assets


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--run', required=True, type=common.existing_folder, help='a train_concept output folder')
    parser.add_argument('--checkpoint', choices=('last', 'best'), default='last')
    parser.add_argument('--episodes', type=common.count, default=100)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--dest', type=common.output_folder, default=os.path.join(assets.ASSETS_DIR, 'weights'))
    args = parser.parse_args(argv)
    try:
        provenance = shipping.ship_concept(args.run, args.dest, args.checkpoint, args.episodes, args.seed)
    except ValueError as e:
        parser.error(str(e))
    evaluated = provenance['evaluation']
    print(f'{provenance["concept"]}: {100 * evaluated["success_rate"]:.1f}% of {evaluated["episodes"]} '
          f'episodes succeeded (checkpoint after {provenance["trained_env_steps"]} steps); outcomes '
          f'{evaluated["outcomes"]}; mean return {evaluated["mean_return"]:.2f}')
    print(f'shipped {os.path.join(args.dest, provenance["concept"] + ".npz")} and {provenance["concept"]}.json')
    return provenance


if __name__ == '__main__':
    main()
