"""Shipped weights: they load as concepts, solve their own tasks, and run in a network."""

import os

import numpy as np
import pytest

from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import evaluation
import tasks
from tasks import stack


@pytest.mark.parametrize('name', ['stack', 'orient', 'lift'])
def test_shipped_policy_solves_its_task(name):
    overrides = learned.trained_overrides(learned.WEIGHTS_DIR, name)
    definition = tasks.make_definition(name, **overrides)  # Its state options, as it was trained.
    policy = learned.load_trpo_policy(os.path.join(learned.WEIGHTS_DIR, f'{name}.npz'), definition)
    result = evaluation.evaluate_concept(policy._actor, definition.name, episodes=10, seed=123,
                                         overrides=overrides)
    assert result.success_rate >= 0.9, result.outcomes  # 100 of 100 each in assets/weights/<name>.json's evaluation.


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
