"""The library API: training a selector and a concept from Python, resumable runs, and one evaluation."""

import dataclasses
import json
import os
import re
import subprocess
import sys

import pytest

from agents.dqn import config as dqn_config
from cnrl_suite import evaluation
from cnrl_suite import library
from cnrl_suite import training
from cnrl_suite.training import runs

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_TINY_SELECTOR = training.SelectorTrainingConfig(network='flat', concepts='scripted', max_env_steps=300,
                                                  eval_every=1, eval_episodes=1)


def test_a_selector_trains_from_python_and_resumes(tmp_path):
    dqn = dqn_config.DQNConfig(learning_starts=10)
    first = training.train_selector(_TINY_SELECTOR, dqn, out_dir=str(tmp_path), seed=3)
    assert first.env_steps >= 300 and first.episodes == len(first.evaluations)
    assert first.settings['dqn_overrides'] == {'learning_starts': 10}
    assert first.checkpoint == str(tmp_path / 'dqn.npz')
    stored = json.loads((tmp_path / 'result.json').read_text())
    assert stored == json.loads(json.dumps(first.to_dict()))
    for name in ('dqn.npz', 'progress.json', 'metrics.csv', 'learning_curve.png'):
        assert (tmp_path / name).exists(), name
    # A larger budget in the same folder goes on from the checkpoint, keeping the evaluations so far.
    longer = training.train_selector(dataclasses.replace(_TINY_SELECTOR, max_env_steps=600), dqn,
                                     out_dir=str(tmp_path), seed=3)
    assert longer.env_steps >= 600 and longer.episodes > first.episodes
    assert longer.evaluations[:len(first.evaluations)] == first.evaluations
    assert longer.decisions > first.decisions


def test_a_run_folder_refuses_other_settings(tmp_path):
    training.train_selector(_TINY_SELECTOR, out_dir=str(tmp_path), seed=0)
    with pytest.raises(ValueError, match='holds a run with'):
        training.train_selector(_TINY_SELECTOR, out_dir=str(tmp_path), seed=1)


@pytest.mark.parametrize('changes, message', [
    (dict(eval_every=0), '`eval_every` must be >= 1, got 0'),
    (dict(eval_episodes=-2), '`eval_episodes` must be >= 1, got -2'),
    (dict(max_env_steps=2.5), '`max_env_steps` must be an integer, got 2.5'),
    (dict(selector='grasp'), "the flat network has no selector 'grasp'"),
    (dict(invalid_child='skip'), "`invalid_child` must be one of 'mask', 'noop', got 'skip'"),
    (dict(invalid_choice_penalty=float('nan')), '`invalid_choice_penalty` must be a finite number, got nan'),
])
def test_selector_training_configs_are_checked(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        dataclasses.replace(_TINY_SELECTOR, **changes)


@pytest.mark.parametrize('changes, message', [
    (dict(concept='pour'), "`concept` must be one of 'orient', 'lift', 'stack', 'grasp_and_stack', got 'pour'"),
    (dict(steps=0), '`steps` must be >= 1, got 0'),
    (dict(eval_every=0), '`eval_every` must be >= 1, got 0'),
    (dict(replay_failed_starts=1.0), r'`replay_failed_starts` must be in \[0, 1\), got 1.0'),
    (dict(task_overrides={'alpha_hh': 1}), r"unknown LiftConfig fields \['alpha_hh'\]"),
])
def test_concept_training_configs_are_checked(changes, message):
    with pytest.raises(ValueError, match=message):
        training.ConceptTrainingConfig(**dict(dict(concept='lift', steps=1024), **changes))


def test_a_concept_trains_from_python(tmp_path):
    config = training.ConceptTrainingConfig('orient', steps=1024, workers=0, eval_every=1, eval_episodes=2)
    result = training.train_concept(config, out_dir=str(tmp_path), seed=0)
    assert (result.env_steps, result.updates) == (1024, 1)
    assert [e['updates'] for e in result.evaluations] == [1]
    assert result.final_success_rate == result.evaluations[-1]['success_rate']
    assert result.env_steps_to_95 is None or result.env_steps_to_95 == 1024
    assert result.commands == [f'train_concept({config!r}, seed=0)']
    for name in ('trpo.npz', 'best.npz', 'metrics.csv', 'evaluations.csv', 'learning_curve.png'):
        assert (tmp_path / name).exists(), name
    assert json.loads((tmp_path / 'result.json').read_text())['env_steps'] == 1024


def test_changed_fields_name_only_what_differs_from_the_base():
    base = dqn_config.DQNConfig()
    assert runs.changed_fields(base, base) == {}
    assert runs.changed_fields(dqn_config.DQNConfig(gradient_steps=4, hidden_sizes=(32,)), base) == {
        'gradient_steps': 4, 'hidden_sizes': [32]}


def test_evaluate_network_is_what_launch_evaluate_prints(tmp_path):
    out = tmp_path / 'eval.json'
    subprocess.run([sys.executable, '-m', 'launch.evaluate', '--network', 'multilevel', '--concepts',
                    'learned', '--episodes', '6', '--seed', '7', '--json', str(out), '--no-progress'],
                   cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    printed = json.loads(out.read_text())
    measured = evaluation.evaluate_network(library.build('multilevel', 'learned'), episodes=6, seed=7)
    for key in ('episodes', 'successes', 'success_rate', 'env_steps', 'failures', 'failure_causes',
                'failed_episodes', 'activations', 'activation_outcomes', 'concept_steps', 'decisions',
                'mean_return'):
        assert printed[key] == json.loads(json.dumps(measured.to_dict()[key])), key
    # Every activation that began ended, and the root once per episode.
    ended = {c: sum(o.values()) for c, o in measured.activation_outcomes.items()}
    assert ended == measured.activations and ended[library.ROOT] == 6


def test_evaluations_refuse_no_episodes():
    with pytest.raises(ValueError, match='`episodes` must be a positive integer, got 0'):
        evaluation.evaluate_network(library.build('flat', 'scripted'), episodes=0, seed=0)
