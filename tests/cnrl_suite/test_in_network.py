"""Going round the concepts: a step is kept only if the network does better, a round that keeps none
ends the run, and a run started again skips what it finished."""

import json
import os
import subprocess
import sys

import pytest

from cnrl_suite import learned
from cnrl_suite.training import in_network

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class _Steps:
    """Stands in for training, shipping and the network's evaluation: each evaluation's successes in turn."""

    def __init__(self, monkeypatch, successes):
        self.successes, self.trained, self.bonuses, self.handoff_concepts = list(successes), [], [], []
        self.task_overrides = []
        monkeypatch.setattr(in_network.concept_training, 'train_concept', self._train)
        monkeypatch.setattr(in_network.shipping, 'ship_concept', lambda run, dest, episodes: None)
        monkeypatch.setattr(in_network.InNetworkTraining, '_evaluate', self._evaluate)

    def _train(self, config, out_dir, progress_bar, seed):
        del progress_bar, seed  # Unused.
        self.trained.append(config.concept)
        self.bonuses.append(config.successor_bonus)
        self.handoff_concepts.append(config.handoff_concepts)
        self.task_overrides.append(dict(config.task_overrides))
        os.makedirs(out_dir, exist_ok=True)
        with open(os.path.join(out_dir, 'progress.json'), 'w') as f:
            json.dump(dict(wall_seconds=1.0), f)
        return type('Result', (), dict(final_success_rate=1.0, env_steps=1024))()

    def _evaluate(self, weights_dir):
        del weights_dir  # Unused.
        return dict(successes=self.successes.pop(0), failures_by_concept={}, failure_causes={}, wall_seconds=0.0)


def test_steps_are_kept_only_when_the_network_does_better_and_a_round_without_one_ends(monkeypatch, tmp_path):
    # Start 980; round 0: stack 985 (kept), lift 985 (not more: dropped); round 1: stack 984, lift 983.
    steps = _Steps(monkeypatch, [980, 985, 985, 984, 983])
    config = in_network.InNetworkConfig(concepts=('stack', 'lift'), rounds=5)
    state = in_network.InNetworkTraining(str(tmp_path), config, seed=0).run()
    assert [(s['round'], s['concept'], s['kept']) for s in state['steps']] == [
        (0, 'stack', True), (0, 'lift', False), (1, 'stack', False), (1, 'lift', False)]
    assert steps.trained == ['stack', 'lift', 'stack', 'lift'] and not steps.successes  # Round 2 never ran.
    assert sorted(os.listdir(tmp_path / 'weights')) == ['lift.json', 'lift.npz', 'orient.json', 'orient.npz',
                                                        'stack.json', 'stack.npz']
    # Started again, it has nothing left to do.
    again = _Steps(monkeypatch, [])
    assert in_network.InNetworkTraining(str(tmp_path), config, seed=0).run() == state and not again.trained


def test_a_run_started_again_goes_on_from_its_last_finished_step(monkeypatch, tmp_path):
    config = in_network.InNetworkConfig(concepts=('stack', 'lift'), rounds=1)
    _Steps(monkeypatch, [980, 981, 979])
    state = dict(in_network.InNetworkTraining(str(tmp_path), config, seed=0).run())
    assert [s['concept'] for s in state['steps']] == ['stack', 'lift']
    del state['steps'][-1]  # As if killed before the last step finished.
    (tmp_path / in_network.STATE_FILE).write_text(json.dumps(state))
    resumed = _Steps(monkeypatch, [982])
    final = in_network.InNetworkTraining(str(tmp_path), config, seed=0).run()
    assert resumed.trained == ['lift'] and [s['network']['successes'] for s in final['steps']] == [981, 982]
    with pytest.raises(ValueError, match='holds a run with'):
        in_network.InNetworkTraining(str(tmp_path), config, seed=1)


def test_a_successor_bonus_goes_to_every_concept_but_stack_and_only_then_into_the_settings(monkeypatch, tmp_path):
    steps = _Steps(monkeypatch, [980, 979, 978, 977])
    config = in_network.InNetworkConfig(rounds=1, successor_bonus=25.0)
    in_network.InNetworkTraining(str(tmp_path), config, seed=0).run()
    assert list(zip(steps.trained, steps.bonuses)) == [('stack', 0.0), ('lift', 25.0), ('orient', 25.0)]
    assert config.settings(0)['successor_bonus'] == 25.0
    assert 'successor_bonus' not in in_network.InNetworkConfig().settings(0)  # Older runs still resume.


def test_the_scripted_network_can_hand_over_and_is_then_in_the_settings(monkeypatch, tmp_path):
    steps = _Steps(monkeypatch, [980, 979, 978])
    config = in_network.InNetworkConfig(concepts=('stack', 'lift'), rounds=1, handoff_concepts='scripted')
    state = in_network.InNetworkTraining(str(tmp_path), config, seed=0).run()
    assert steps.handoff_concepts == ['scripted', 'scripted']
    assert [s['training_env_steps'] for s in state['steps']] == [1024, 1024]
    assert state['settings']['handoff_concepts'] == 'scripted'
    assert 'handoff_concepts' not in in_network.InNetworkConfig().settings(0)  # Older runs still resume.


def test_task_changes_go_over_the_trained_overrides_of_their_concept_only(monkeypatch, tmp_path):
    steps = _Steps(monkeypatch, [980, 981, 979])
    config = in_network.InNetworkConfig(concepts=('lift', 'stack'), rounds=1,
                                        task_changes={'lift': {'long_axis_range': 0.04, 'alpha_h': 1.0}})
    in_network.InNetworkTraining(str(tmp_path), config, seed=0).run()
    shipped_lift = learned.trained_overrides(learned.WEIGHTS_DIR, 'lift')
    assert shipped_lift['alpha_h'] == 0.5
    assert steps.task_overrides == [dict(shipped_lift, long_axis_range=0.04, alpha_h=1.0),
                                    learned.trained_overrides(learned.WEIGHTS_DIR, 'stack')]
    assert config.settings(0)['task_changes'] == {'lift': {'long_axis_range': 0.04, 'alpha_h': 1.0}}
    assert 'task_changes' not in in_network.InNetworkConfig().settings(0)  # Older runs still resume.


def test_the_launcher_reads_task_changes_and_refuses_one_without_its_concept(capsys, tmp_path):
    from launch import train_in_network  # pylint: disable=import-outside-toplevel
    with pytest.raises(SystemExit):
        train_in_network.main(['--out', str(tmp_path / 'run'), '--set', 'long_axis_range=0.04'])
    assert 'CONCEPT.FIELD=VALUE' in capsys.readouterr().err
    read = train_in_network._task_changes  # pylint: disable=protected-access
    changes = read(['lift.long_axis_range=0.04', 'lift.alpha_h=1.0'])
    assert changes == {'lift': {'long_axis_range': 0.04, 'alpha_h': 1.0}}


@pytest.mark.parametrize('fields, message', [
    (dict(handoff_concepts='random'), 'handoff_concepts'),
    (dict(successor_bonus=-1.0), 'successor_bonus'),
    (dict(concepts=('stack', 'stack')), 'at most once'),
    (dict(concepts=('staging_2',)), 'at most once'),
    (dict(concepts=()), 'at most once'),
    (dict(handoff_share=0.0), 'handoff_share'),
    (dict(start_weights='assets'), 'holds no stack.npz'),
    (dict(concepts=('stack',), task_changes={'lift': {'long_axis_range': 0.04}}), 'does not train'),
])
def test_bad_configs_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        in_network.InNetworkConfig(**fields)


def test_the_launcher_trains_ships_and_judges_a_step_end_to_end(tmp_path):
    out = tmp_path / 'in-network'
    result = subprocess.run(
        [sys.executable, '-m', 'launch.train_in_network', '--out', str(out), '--concepts', 'stack', '--rounds', '1',
         '--steps', '512', '--eval-every', '1', '--eval-episodes', '1', '--network-episodes', '2',
         '--ship-episodes', '1', '--workers', '0', '--no-progress'],
        cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    assert 'round 0 stack: ' in result.stdout
    state = json.loads((out / in_network.STATE_FILE).read_text())
    step = state['steps'][0]
    assert step['kept'] == (step['network']['successes'] > state['start']['network']['successes'])
    shipped = json.loads((out / 'candidates' / 'round-0-stack' / 'stack.json').read_text())
    assert shipped['network_handoffs']['weights'] == str(out / 'weights')
    assert shipped['network_handoffs']['concept_weights'] == learned.weights_digests()  # A copy of the shipped.
    assert shipped['init_from'] == str(out / 'weights' / 'stack.npz')
