"""Starts made by a concept network: the network's state at the concept's start, exactly, and nothing else."""

import shutil

import numpy as np
import pytest

from cnrl_suite import handoff_starts
from cnrl_suite import handoffs
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite.training import concept as concept_training
import tasks
from tasks.shared import recorded_starts

_SCRIPTED = dict(concepts='scripted')  # No checkpoints to load: the hand-off mechanics alone.


def _network_first_start(concept, seed):
    """The physics state at `concept`'s first start in the scripted two-level network's episode at `seed`."""
    loop = hierarchy.HierarchicalLoop(library.build('multilevel', 'scripted'),
                                      tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    recorder = handoffs.ActivationRecorder(loop, concept, loop.network[concept].definition)
    loop.logger = recorder
    loop.run_episode()
    return recorder.physics_states[0]


class _EveryStackStep:
    """A loop logger keeping the physics state after every step of each Stack activation, and how long
    each activation ran."""

    def __init__(self, loop):
        self._loop, self.activations, self._open = loop, [], None

    def write(self, event):
        if event['kind'] == 'decision' and event['decision'].choice == 'stack':
            self._open = []
        elif event['kind'] == 'step' and self._open is not None:
            self._open.append(recorded_starts.physics_state(self._loop.environment.physics))
            for termination in event['record'].terminations:
                if termination.concept == 'stack':
                    assert termination.steps == len(self._open)
                    self.activations.append(self._open)
                    self._open = None


def test_states_saved_at_a_step_are_those_of_the_activations_still_running_then():
    loop = hierarchy.HierarchicalLoop(library.build('multilevel', 'scripted'),
                                      tasks.load('grasp_and_stack', seed=5), keep_trace=False)
    step = 12
    recorder = handoffs.ActivationRecorder(loop, 'stack', loop.network['stack'].definition, save_at_step=step)
    every_step = _EveryStackStep(loop)
    loop.logger = hierarchy.Loggers([recorder, every_step])
    for _ in range(4):
        loop.run_episode()
    lengths = [len(states) for states in every_step.activations]
    expected = [states[step - 1] for states in every_step.activations if len(states) > step]
    assert min(lengths) <= step < max(lengths)  # Some activations end before the step, some run past it.
    assert len(recorder.physics_states) == len(expected) == sum(n > step for n in lengths)
    for got, want in zip(recorder.physics_states, expected):
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match='`save_at_step` must be 0'):
        handoffs.ActivationRecorder(loop, 'stack', loop.network['stack'].definition, save_at_step=-1)


@pytest.mark.parametrize('concept', ['lift', 'stack'])
def test_a_handoff_is_the_networks_state_where_it_starts_the_concept(concept):
    starts = handoff_starts.HandoffStarts(handoff_starts.NetworkHandoffs(concept, **_SCRIPTED), None)
    for seed in (5, 6):  # The second reuses the network's environment.
        state = starts.draw(np.random.RandomState(seed))
        expected = _network_first_start(concept, np.random.RandomState(seed).randint(2 ** 31))
        for got, want in zip(state, expected):
            np.testing.assert_array_equal(got, want)
    assert starts.network_steps > 0 and starts.episodes_without_start == 0


def test_the_task_begins_from_the_handoff_for_its_share_of_resets():
    parametric = []
    handoffs_ = handoff_starts.NetworkHandoffs('lift', share=0.5, **_SCRIPTED)
    starts = handoff_starts.HandoffStarts(handoffs_, lambda *args: parametric.append(args))
    environment = tasks.load('lift', seed=0)
    physics = environment.physics
    random_state, mirror = np.random.RandomState(0), np.random.RandomState(0)
    expected_parametric = 0
    for _ in range(8):
        before = starts.network_steps
        starts(physics, None, None, random_state)
        if mirror.uniform() >= 0.5:
            expected_parametric += 1
            assert starts.network_steps == before
        else:
            mirror.randint(2 ** 31)
            assert starts.network_steps > before
    assert 0 < expected_parametric < 8 and len(parametric) == expected_parametric


def test_the_training_task_starts_where_the_network_hands_over():
    environment = concept_training.training_environment(
        'stack', {}, 0.0, seed=2, handoffs=handoff_starts.NetworkHandoffs('stack', **_SCRIPTED))
    timestep = environment.reset()
    expected = _network_first_start('stack', np.random.RandomState(2).randint(2 ** 31))
    # The task drew its hand-off from its random state; its first observation is the network's state.
    np.testing.assert_array_equal(environment.physics.data.qpos, expected[0])
    definition = environment.task.definition
    features = definition.features(environment.task.world_state, environment.task.context)
    for key, value in features.items():
        np.testing.assert_array_equal(timestep.observation[key], value)


def test_a_network_that_never_starts_the_concept_is_a_clear_error(monkeypatch):
    starts = handoff_starts.HandoffStarts(handoff_starts.NetworkHandoffs('stack', **_SCRIPTED), None)
    loop = starts._network_loop()  # pylint: disable=protected-access
    monkeypatch.setattr(loop, 'advance', lambda **kwargs: 'episode_end')
    monkeypatch.setattr(handoff_starts, 'MAX_TRIES', 3)
    with pytest.raises(RuntimeError, match="did not start 'stack' in 3 episodes"):
        starts.draw(np.random.RandomState(0))
    assert starts.episodes_without_start == 3


@pytest.mark.parametrize('fields, message', [
    (dict(concept='staging_2'), 'concept'),
    (dict(concept='stack', share=0.0), 'share'),
    (dict(concept='stack', network='tree'), 'network'),
    (dict(concept='stack', concepts='borrowed'), 'concepts'),
])
def test_bad_handoffs_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        handoff_starts.NetworkHandoffs(**fields)


def test_handoffs_start_only_their_own_concepts_task():
    with pytest.raises(ValueError, match="hand-offs of 'stack' cannot start the task of 'lift'"):
        handoff_starts.NetworkHandoffs('stack').apply(tasks.load('lift', seed=0))


def test_training_configs_refuse_handoffs_they_cannot_use():
    with pytest.raises(ValueError, match='network hand-offs start a concept of the network'):
        concept_training.ConceptTrainingConfig('grasp_and_stack', steps=1, network_handoffs=0.5)
    with pytest.raises(ValueError, match='set network_handoffs as well'):
        concept_training.ConceptTrainingConfig('stack', steps=1, handoff_weights='assets/weights')
    config = concept_training.ConceptTrainingConfig('stack', steps=1, network_handoffs=0.5,
                                                    handoff_weights='runs/weights')
    settings = config.settings(0, config.base_trpo_config())  # A resume on other hand-offs is refused.
    assert (settings['network_handoffs'], settings['handoff_weights']) == (0.5, 'runs/weights')
    assert 'network_handoffs' not in concept_training.ConceptTrainingConfig('stack', steps=1).settings(
        0, config.base_trpo_config())
    assert 'handoff_concepts' not in settings  # The learned network, as before the field existed.
    with pytest.raises(ValueError, match='handoff_concepts names the network'):
        concept_training.ConceptTrainingConfig('stack', steps=1, handoff_concepts='mixed')
    with pytest.raises(ValueError, match='concepts'):
        concept_training.ConceptTrainingConfig('stack', steps=1, network_handoffs=1.0, handoff_concepts='borrowed')
    mixed = concept_training.ConceptTrainingConfig('stack', steps=1, network_handoffs=1.0, handoff_concepts='mixed')
    assert mixed.handoffs().concepts == 'mixed'
    assert mixed.settings(0, mixed.base_trpo_config())['handoff_concepts'] == 'mixed'


def test_starts_of_the_same_network_share_one_loop_until_its_weights_change(tmp_path):
    weights = tmp_path / 'weights'
    shutil.copytree(learned.WEIGHTS_DIR, weights)
    handoffs = handoff_starts.NetworkHandoffs('stack', weights_dir=str(weights), concepts='scripted')
    first = handoff_starts.HandoffStarts(handoffs, None)._network_loop()  # pylint: disable=protected-access
    again = handoff_starts.HandoffStarts(handoffs, None)._network_loop()  # pylint: disable=protected-access
    assert again is first  # An evaluation's task loads no checkpoints again.
    shutil.copy(weights / 'stack.npz', weights / 'orient.npz')  # Other weights under the same folder name.
    assert handoff_starts.network_loop(handoffs) is not first
