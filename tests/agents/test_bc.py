"""Behaviour cloning of TRPO's networks (`agents.bc.learning`): the fits learn, and bad data is refused."""

import jax
import numpy as np
import pytest

from agents.bc import learning
from agents.trpo import networks as trpo_networks


def _target(observations):
    """A smooth map into [-1, 1]: what a demonstrator's actions might be."""
    return np.tanh(observations @ np.array([[0.8, -0.5], [0.3, 0.9], [-0.6, 0.2]], np.float32))


def _problem(value_extra_inputs=0):
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(2000, 3)).astype(np.float32)
    networks = trpo_networks.make_networks(3, 2, (32, 32), initial_log_std=-1.0,
                                           value_extra_inputs=value_extra_inputs)
    policy, value = trpo_networks.init_params(networks, jax.random.PRNGKey(0))
    returns = (observations.sum(axis=1) ** 2 / 3).astype(np.float32)
    extras = rng.uniform(size=(2000, value_extra_inputs)).astype(np.float32) if value_extra_inputs else None
    demonstrations = learning.Demonstrations(observations, _target(observations), returns, extras)
    return networks, policy, value, demonstrations


def test_clone_fits_the_actions_and_returns_and_keeps_the_log_std():
    networks, policy, value, demonstrations = _problem()
    config = learning.CloningConfig(policy_steps=1500, value_steps=1500)
    cloned_policy, cloned_value, figures = learning.clone(networks, policy, value, demonstrations, config)
    # The initial policy's mean is near 0 (normc 0.01 head): its error is the actions' mean square.
    assert figures['policy_mse_before'] == pytest.approx(
        np.mean(np.sum(demonstrations.actions ** 2, axis=1)), rel=0.05)
    assert figures['policy_mse_after'] < 0.02 * figures['policy_mse_before']
    assert figures['value_mse_after'] < 0.1 * figures['value_mse_before']
    np.testing.assert_array_equal(cloned_policy['~']['log_std'], np.full(2, -1.0, np.float32))
    # Unseen observations: the mean generalizes, it does not only remember.
    unseen = np.random.default_rng(1).normal(size=(500, 3)).astype(np.float32)
    mean, _ = networks.policy.apply(cloned_policy, unseen)
    assert np.mean(np.sum((np.asarray(mean) - _target(unseen)) ** 2, axis=1)) < 0.05 * figures['policy_mse_before']


def test_clone_is_seeded_and_skips_a_fit_of_no_steps():
    networks, policy, value, demonstrations = _problem()
    config = learning.CloningConfig(policy_steps=50, value_steps=0)
    first = learning.clone(networks, policy, value, demonstrations, config, seed=3)
    again = learning.clone(networks, policy, value, demonstrations, config, seed=3)
    for a, b in zip(jax.tree.leaves(first[:2]), jax.tree.leaves(again[:2])):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(jax.tree.leaves(first[1]), jax.tree.leaves(value)):
        np.testing.assert_array_equal(a, b)  # value_steps=0 leaves the value function as it was.
    assert first[2]['value_mse_after'] == first[2]['value_mse_before']


def test_clone_feeds_the_value_function_its_extra_inputs():
    networks, policy, value, demonstrations = _problem(value_extra_inputs=1)
    _, _, figures = learning.clone(networks, policy, value, demonstrations,
                                   learning.CloningConfig(policy_steps=0, value_steps=300))
    assert figures['value_mse_after'] < figures['value_mse_before']
    with pytest.raises(ValueError, match='needs value_extras|need value_extras'):
        learning.clone(networks, policy, value, demonstrations._replace(value_extras=None))


def test_clone_refuses_demonstrations_that_do_not_fit():
    networks, policy, value, demonstrations = _problem()
    with pytest.raises(ValueError, match='do not fit networks of 3 and 2'):
        learning.clone(networks, policy, value, demonstrations._replace(actions=np.zeros((2000, 4), np.float32)))
    with pytest.raises(ValueError, match='as many observations, actions and returns'):
        learning.clone(networks, policy, value, demonstrations._replace(returns=np.zeros(5, np.float32)))
    with pytest.raises(ValueError, match='policy_steps'):
        learning.CloningConfig(policy_steps=-1)
