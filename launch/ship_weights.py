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
import shutil
import subprocess

from launch import common
from launch import evaluate_concept
from tasks.shared import assets
from tasks.shared import recorded_starts


def _commit():
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--run', required=True, help='a train_concept output folder')
    parser.add_argument('--checkpoint', choices=('last', 'best'), default='last')
    parser.add_argument('--episodes', type=int, default=100)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--dest', default=os.path.join(assets.ASSETS_DIR, 'weights'))
    args = parser.parse_args(argv)
    progress_path = os.path.join(args.run, 'progress.json')
    if not os.path.exists(progress_path):
        parser.error(f'{args.run} holds no train_concept run (no progress.json)')
    progress = common.read_json(progress_path)
    settings = progress['settings']
    concept, overrides = settings['concept'], settings.get('overrides', {})
    checkpoint = os.path.join(args.run, 'trpo.npz' if args.checkpoint == 'last' else 'best.npz')
    os.makedirs(args.dest, exist_ok=True)
    weights = os.path.join(args.dest, f'{concept}.npz')
    shutil.copyfile(checkpoint, weights + '.tmp')
    os.replace(weights + '.tmp', weights)
    evaluate_argv = ['--concept', concept, '--checkpoint', os.path.relpath(weights), '--episodes',
                     str(args.episodes), '--seed', str(args.seed)]
    for key, value in overrides.items():
        evaluate_argv += ['--set', f'{key}={value!r}']
    evaluation = evaluate_concept.main(evaluate_argv)
    provenance = dict(
        concept=concept,
        weights=f'{concept}.npz (agents.trpo checkpoint: policy, value function, observation normalizer)',
        commands=progress.get('commands', []), seed=settings['seed'], overrides=overrides,
        trpo_overrides=settings.get('trpo_overrides', {}),
        checkpoint=f'{args.checkpoint} ({os.path.basename(checkpoint)} of {args.run})',
        trained_env_steps=evaluation['trained_steps'], wall_seconds=round(progress['wall_seconds']),
        machine='2 CPU cores, no GPU', code_commit=_commit(),
        first_training_evaluation_at_95_percent=common.first_evaluation_reaching(progress['evaluations'], 0.95),
        first_training_evaluation_at_100_percent=common.first_evaluation_reaching(progress['evaluations'], 1.0),
        training_evaluation_episodes=progress.get('eval_episodes'),
        evaluation=dict(command='python -m launch.evaluate_concept ' + ' '.join(evaluate_argv),
                        episodes=args.episodes, seed=args.seed, success_rate=evaluation['success_rate'],
                        outcomes=evaluation['outcomes'], mean_return=round(evaluation['mean_return'], 3)))
    if settings.get('init_from'):
        base_json = os.path.splitext(settings['init_from'])[0] + '.json'
        provenance['init_from'] = settings['init_from']
        provenance['init_from_provenance'] = common.read_json(base_json) if os.path.exists(base_json) else None
    if overrides.get('recorded_starts'):
        recorded = recorded_starts.RecordedStarts(overrides['recorded_starts'])
        provenance['recorded_starts_commands'] = recorded.commands
        provenance['recorded_starts_concept_weights'] = recorded.concept_weights
    common.write_json_atomically(os.path.join(args.dest, f'{concept}.json'), provenance)
    print(f'shipped {weights} and {concept}.json')
    return provenance


if __name__ == '__main__':
    main()
