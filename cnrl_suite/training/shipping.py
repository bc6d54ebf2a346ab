"""Shipping a trained concept: its checkpoint into a weights folder, with the provenance beside it.

Concept networks read the provenance's task overrides back (`cnrl_suite.learned.trained_overrides`), so
a shipped concept runs with the terminals it was trained in.
"""

import os
import shutil
import subprocess
from typing import Optional

from agents import checkpointing
from cnrl_suite import evaluation
from cnrl_suite import recipes
from cnrl_suite.training import cloning
from cnrl_suite.training import runs
from tasks.shared import recorded_starts


def _commit():
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _evaluation_command(concept, weights, episodes, seed, overrides) -> str:
    words = ['python -m launch.evaluate_concept', '--concept', concept, '--checkpoint', os.path.relpath(weights),
             '--episodes', str(episodes), '--seed', str(seed)]
    for key, value in overrides.items():
        words += ['--set', f'{key}={value!r}']
    return ' '.join(words)


def copy_atomically(source: str, dest: str) -> None:
    """`source` copied to `dest` by `checkpointing.write_atomically`: the old file or the new one, never torn."""
    with open(source, 'rb') as f:
        checkpointing.write_atomically(dest, lambda out: shutil.copyfileobj(f, out))


def ship_clone(clone_dir: str, dest: str) -> dict:
    """Copies a `clone_concept` run's `clone.npz` to `dest/<concept>.npz` and writes `dest/<concept>.json`:
    its `clone.json` (command, settings, demonstrations, fits and the clone's evaluation), where it came
    from and the code's commit. Returns that provenance."""
    path = os.path.join(clone_dir, cloning.PROVENANCE_FILE)
    if not os.path.exists(path):
        raise ValueError(f'{clone_dir} holds no finished clone_concept run (no {cloning.PROVENANCE_FILE})')
    provenance = runs.read_json(path)
    concept = provenance['concept']
    os.makedirs(dest, exist_ok=True)
    copy_atomically(os.path.join(clone_dir, cloning.CLONE_FILE), os.path.join(dest, f'{concept}.npz'))
    provenance.update(weights=f'{concept}.npz (agents.trpo checkpoint: policy, value function, observation '
                      'normalizer, fitted to the scripted concept)',
                      checkpoint=f'{cloning.CLONE_FILE} of {clone_dir}', code_commit=_commit())
    runs.write_json_atomically(os.path.join(dest, f'{concept}.json'), provenance)
    return provenance


def _training_provenance(run_dir: str, checkpoint_file: str) -> dict:
    """What a `train_concept` run's checkpoint `checkpoint_file` was trained with: the commands, seed,
    overrides, wall time, the samples at which training evaluations first reached 95% and 100%, the
    recipe it followed, and (fine-tuned) the provenance of the checkpoint it started from."""
    progress = runs.read_json(os.path.join(run_dir, runs.PROGRESS_FILE))
    settings = progress['settings']
    evaluations = progress['evaluations']
    provenance = dict(
        concept=settings['concept'], commands=progress.get('commands', []), seed=settings['seed'],
        overrides=settings.get('overrides', {}), trpo_overrides=settings.get('trpo_overrides', {}),
        checkpoint=f'{checkpoint_file} of {run_dir}', wall_seconds=round(progress['wall_seconds']),
        machine='2 CPU cores, no GPU',
        first_training_evaluation_at_95_percent=runs.first_evaluation_reaching(evaluations, runs.SUCCESS_TARGET),
        first_training_evaluation_at_100_percent=runs.first_evaluation_reaching(evaluations, 1.0),
        training_evaluation_episodes=progress.get('eval_episodes'))
    recipe = [r.concept for r in recipes.CONCEPTS if recipes.matches(r, settings)]
    provenance['recipe'] = recipe[0] if recipe else None  # The `cnrl_suite.recipes` recipe it followed.
    if settings.get('init_from'):
        provenance['init_from'] = settings['init_from']
        provenance['init_from_provenance'] = base_provenance(settings['init_from'])
    if settings.get('network_handoffs'):
        provenance['network_handoffs'] = dict(share=settings['network_handoffs'],
                                              weights=settings.get('handoff_weights'),
                                              concepts=settings.get('handoff_concepts', 'learned'),
                                              concept_weights=progress.get('handoff_concept_weights'))
    overrides = provenance['overrides']
    if overrides.get('recorded_starts'):
        recorded = recorded_starts.RecordedStarts(overrides['recorded_starts'])
        provenance['recorded_starts_commands'] = recorded.commands
        provenance['recorded_starts_concept_weights'] = recorded.concept_weights
    return provenance


def base_provenance(checkpoint: str) -> Optional[dict]:
    """The provenance of a checkpoint a run was fine-tuned from: the shipped `.json` beside it, or, for a
    `train_concept` run's own checkpoint, what that run was trained with; None where neither is there."""
    shipped = os.path.splitext(checkpoint)[0] + '.json'
    if os.path.exists(shipped):
        return runs.read_json(shipped)
    run_dir = os.path.dirname(checkpoint)
    if os.path.exists(os.path.join(run_dir, runs.PROGRESS_FILE)):
        return _training_provenance(run_dir, os.path.basename(checkpoint))
    return None


def ship_concept(run_dir: str, dest: str, checkpoint: str = 'last', episodes: int = 100, seed: int = 0) -> dict:
    """Copies `run_dir`'s checkpoint (`'last'`: `trpo.npz`, `'best'`: `best.npz`) to `dest/<concept>.npz`,
    evaluates it in the concept's task with the overrides it was trained with, and writes
    `dest/<concept>.json`: the training commands, seed, overrides, samples, wall time, the samples at
    which training evaluations first reached 95% and 100%, and this evaluation. Returns that provenance.

    A fine-tuned run also carries the provenance of the checkpoint it started from (the `.json` beside
    it, or the run it came from), a run on recorded starts the command that recorded them, and a run on
    network hand-offs the digests of the frozen concepts that made them.
    """
    if not os.path.exists(os.path.join(run_dir, runs.PROGRESS_FILE)):
        raise ValueError(f'{run_dir} holds no train_concept run (no {runs.PROGRESS_FILE})')
    if checkpoint not in ('last', 'best'):
        raise ValueError(f"`checkpoint` must be 'last' or 'best', got {checkpoint!r}")
    source = os.path.join(run_dir, 'trpo.npz' if checkpoint == 'last' else 'best.npz')
    provenance = _training_provenance(run_dir, os.path.basename(source))
    concept, overrides = provenance['concept'], provenance['overrides']
    os.makedirs(dest, exist_ok=True)
    weights = os.path.join(dest, f'{concept}.npz')
    copy_atomically(source, weights)
    measured = evaluation.evaluate_concept_checkpoint(concept, os.path.relpath(weights), episodes, seed,
                                                      overrides)
    provenance.update(
        weights=f'{concept}.npz (agents.trpo checkpoint: policy, value function, observation normalizer)',
        checkpoint=f'{checkpoint} ({os.path.basename(source)} of {run_dir})',
        trained_env_steps=measured.trained_steps, code_commit=_commit(),
        evaluation=dict(command=_evaluation_command(concept, weights, episodes, seed, overrides),
                        episodes=episodes, seed=seed, success_rate=measured.success_rate,
                        outcomes=measured.outcomes, mean_return=round(measured.mean_return, 3)))
    runs.write_json_atomically(os.path.join(dest, f'{concept}.json'), provenance)
    return provenance
