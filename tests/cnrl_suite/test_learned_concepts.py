"""Shipped weights: they load as concepts, solve their own tasks (Lift the network's hand-offs), and run in a
network."""

import os

import numpy as np
import pytest

from cnrl_suite import handoff_starts
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import evaluation
import tasks
from tasks import stack


def _shipped_policy(name):
    overrides = learned.trained_overrides(learned.WEIGHTS_DIR, name)
    definition = tasks.make_definition(name, **overrides)  # Its state options, as it was trained.
    return learned.load_trpo_policy(os.path.join(learned.WEIGHTS_DIR, f'{name}.npz'), definition), overrides


@pytest.mark.parametrize('name', ['stack', 'orient'])
def test_shipped_policy_solves_its_task(name):
    policy, overrides = _shipped_policy(name)
    result = evaluation.evaluate_concept(policy._actor, name, episodes=10, seed=123, overrides=overrides)
    assert result.success_rate >= 0.9, result.outcomes  # 100 of 100 each in assets/weights/<name>.json's evaluation.


def test_shipped_lift_solves_the_network_s_hand_offs():
    # Fitted and fine-tuned where the network hands Lift over (its own task's starts are others).
    policy, overrides = _shipped_policy('lift')
    environment = handoff_starts.NetworkHandoffs('lift').apply(tasks.load('lift', seed=123, **overrides))
    result = evaluation.evaluate_concept(policy._actor, 'lift', episodes=10, seed=123, environment=environment)
    assert result.success_rate >= 0.9, result.outcomes


def test_mixed_network_uses_shipped_weights_without_glue():
    network = library.build('multilevel', 'mixed')
    for name in ('orient', 'lift', 'stack'):
        shipped = os.path.exists(os.path.join(learned.WEIGHTS_DIR, f'{name}.npz'))
        assert network[name].kind == ('learned' if shipped else 'scripted'), name
    assert network['stack'].kind == 'learned'
    loop = hierarchy.HierarchicalLoop(network, seed=0)
    stack_steps = []
    for _ in range(5):  # Until an episode gets as far as Stack.
        loop.run_episode()
        stack_steps = [r for r in loop.trace if r.path[-1] == 'stack']
        if stack_steps:
            break
    assert stack_steps, 'the learned Stack never ran'
    # The TRPO actor clips in float32, within the environment's own 1e-6 bound tolerance.
    limit = stack.StackConcept().action_spec().maximum + 1e-6
    assert all(np.all(np.abs(r.action[:6]) <= limit) for r in stack_steps)


def test_weight_digests_name_the_files_that_ran(tmp_path):
    (tmp_path / 'lift.npz').write_bytes(b'weights')
    (tmp_path / 'notes.npz').write_bytes(b'not a concept')
    # sha256(b'weights'), first 16 hex digits; concepts without a file are left out.
    assert learned.weights_digests(str(tmp_path)) == {'lift': '9a129038d9a00aed'}


def test_a_checkpoint_is_loaded_once_per_process_and_again_when_the_file_changes(tmp_path):
    copy = tmp_path / 'orient.npz'
    with open(os.path.join(learned.WEIGHTS_DIR, 'orient.npz'), 'rb') as shipped:
        copy.write_bytes(shipped.read())
    trained = learned.trained_overrides(learned.WEIGHTS_DIR, 'orient')
    definition = lambda **changes: tasks.make_definition('orient', **dict(trained, **changes))
    first = learned.load_trpo_policy(str(copy), definition())
    assert learned.load_trpo_policy(str(copy), definition()) is first
    assert learned.load_trpo_policy(str(copy), definition(d_max=0.2)) is not first  # Another task config.
    observation = np.linspace(-1.0, 1.0, first.observation_spec.shape[0])
    os.utime(copy, ns=(1, 1))  # The same weights written again: loaded again, acting the same.
    again = learned.load_trpo_policy(str(copy), definition())
    assert again is not first
    np.testing.assert_array_equal(again(observation), first(observation))
