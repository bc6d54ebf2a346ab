"""The shipped Stack weights: they load as a concept, solve Stack's own task, and run in a network."""

import numpy as np

from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from launch import train_concept
from tasks import stack


def test_shipped_stack_policy_solves_its_task():
    policy = learned.load_trpo_policy(f'{learned.WEIGHTS_DIR}/stack.npz', stack.StackConcept())
    rate, _, outcomes = train_concept.evaluate_policy(policy._actor, 'stack', seed=123, episodes=10)
    assert rate >= 0.9, outcomes  # 100 of 100 in assets/weights/stack.json's evaluation.


def test_mixed_network_uses_learned_stack_without_glue():
    network = library.build('multilevel', 'mixed')
    assert network['stack'].kind == 'learned'
    assert network['orient'].kind == 'scripted'
    loop = hierarchy.HierarchicalLoop(network, seed=0)
    loop.run_episode()
    stack_steps = [r for r in loop.trace if r.path[-1] == 'stack']
    assert stack_steps, 'the learned Stack never ran'
    # The TRPO actor clips in float32, within the environment's own 1e-6 bound tolerance.
    limit = stack.StackConcept().action_spec().maximum + 1e-6
    assert all(np.all(np.abs(r.action[:6]) <= limit) for r in stack_steps)
