"""Tests for the TRPO learner (policy step, value fit, tracing) and numpy actor."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from dm_env import specs

from agents import running_stats
from agents.trpo import actor as trpo_actor
from agents.trpo import config as trpo_config
from agents.trpo import learning
from agents.trpo import losses
from agents.trpo import networks

_OBS, _ACT = 3, 2


def _toy_inputs(seed, batch=128):
    """A batch where actions correlated with obs[0] have positive rewards."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(batch, _OBS)).astype(np.float32)
    actions = rng.normal(size=(batch, _ACT)).astype(np.float32)
    rewards = (actions[:, 0] * obs[:, 0]).astype(np.float32)
    ends = np.zeros(batch, np.float32)
    ends[::16] = 1.0
    return learning.LearnerInputs(
        observations=obs, next_observations=np.roll(obs, -1, 0), update_observations=obs,
        actions=actions, rewards=rewards, discounts=np.ones(batch, np.float32), ends=ends)


def _config(**overrides):
    base = dict(timesteps_per_batch=128, value_minibatch_size=32, num_workers=0)
    base.update(overrides)
    return trpo_config.TRPOConfig(**base)


def _policy_step(config, params, inputs, advantages):
    nets = networks.make_networks(_OBS, _ACT, config.hidden_sizes)
    return nets, learning.policy_step(nets.policy.apply, config, params,
                                      jnp.asarray(inputs.observations),
                                      jnp.asarray(inputs.actions), advantages)


def test_policy_step_respects_trust_region_and_improves_surrogate():
    config = _config()
    nets = networks.make_networks(_OBS, _ACT, config.hidden_sizes)
    params, _ = networks.init_params(nets, jax.random.PRNGKey(0))
    inputs = _toy_inputs(0)
    advantages = jnp.asarray(inputs.rewards - inputs.rewards.mean()) / inputs.rewards.std()
    _, (new_params, metrics) = _policy_step(config, params, inputs, advantages)

    obs, actions = jnp.asarray(inputs.observations), jnp.asarray(inputs.actions)
    old_mean, old_log_std = nets.policy.apply(params, obs)
    kl = float(losses.mean_kl(nets.policy.apply, new_params, obs, old_mean, old_log_std))
    old_log_prob = networks.gaussian_log_prob(old_mean, old_log_std, actions)
    gain = lambda p: float(losses.surrogate(nets.policy.apply, p, obs, actions, advantages,
                                            old_log_prob, 0.0))
    assert metrics['step_accepted'] == 1.0
    assert 0.0 < kl <= 1.5 * config.max_kl
    np.testing.assert_allclose(metrics['mean_kl'], kl, rtol=1e-4)
    improvement = gain(new_params) - gain(params)
    assert improvement > 0
    np.testing.assert_allclose(metrics['surrogate_improvement'], improvement, rtol=1e-3)
    assert 1 <= metrics['line_search_steps'] <= config.line_search_steps


def test_policy_step_with_zero_advantages_keeps_params():
    config = _config()
    nets = networks.make_networks(_OBS, _ACT, config.hidden_sizes)
    params, _ = networks.init_params(nets, jax.random.PRNGKey(0))
    inputs = _toy_inputs(1)
    _, (new_params, metrics) = _policy_step(config, params, inputs,
                                            jnp.zeros(len(inputs.rewards)))
    assert metrics['step_accepted'] == 0.0
    assert metrics['mean_kl'] == 0.0
    jax.tree.map(np.testing.assert_array_equal, new_params, params)


def test_learner_update_compiles_once_and_fits_values():
    config = _config()
    nets = networks.make_networks(_OBS, _ACT, config.hidden_sizes)
    learner = learning.TRPOLearner(nets, config, jax.random.PRNGKey(0))
    losses_before, losses_after = [], []
    for seed in range(4):
        metrics = learner.update(_toy_inputs(seed))
        losses_before.append(metrics['value_loss_before'])
        losses_after.append(metrics['value_loss'])
        assert metrics['mean_kl'] <= 1.5 * config.max_kl
    assert learner.num_traces == 1
    assert int(learner.state.num_updates) == 4
    assert all(after < before for before, after in zip(losses_before, losses_after))


def test_numpy_policy_matches_haiku():
    nets = networks.make_networks(5, 3, (64, 64))
    params, _ = networks.init_params(nets, jax.random.PRNGKey(3))
    params = jax.tree.map(lambda x: x * 3.0, params)  # Larger weights: a real test.
    params['~']['log_std'] = jnp.array([0.1, -0.3, 0.5])
    obs = np.random.default_rng(0).normal(size=(7, 5)).astype(np.float32)
    mean, log_std = nets.policy.apply(params, obs)
    policy = trpo_actor.NumpyGaussianPolicy(jax.device_get(params))
    np.testing.assert_allclose(policy.mean(obs), mean, atol=1e-5)
    np.testing.assert_allclose(policy.log_std, log_std[0], atol=1e-7)


def test_actor_normalizes_like_learner_and_clips_only_env_action():
    nets = networks.make_networks(2, 1, (8,))
    params, _ = networks.init_params(nets, jax.random.PRNGKey(0))
    params['~']['log_std'] = jnp.array([np.log(5.0)], jnp.float32)  # Wide: samples leave [-1, 1].
    params = jax.device_get(params)
    stats = running_stats.RunningMeanStd(2)
    stats.update(np.array([[1.0, 10.0], [3.0, 30.0], [2.0, 20.0]]))
    obs_spec = {'a': specs.Array((1,), np.float64), 'b': specs.Array((1,), np.float64)}
    act_spec = specs.BoundedArray((1,), np.float32, -1.0, 1.0)
    observation = {'b': np.array([25.0]), 'a': np.array([1.5])}

    greedy = trpo_actor.TRPOActor(params, stats.params(), obs_spec, act_spec,
                                  deterministic=True)
    normalized = running_stats.normalize(np.array([[1.5, 25.0]], np.float32), stats.params())
    expected_mean, _ = nets.policy.apply(params, normalized)
    np.testing.assert_allclose(greedy.sample(observation), expected_mean[0], atol=1e-5)

    actor = trpo_actor.TRPOActor(params, stats.params(), obs_spec, act_spec, seed=1)
    samples = np.array([actor.sample(observation) for _ in range(200)])
    assert np.abs(samples).max() > 1.0  # Stored samples are unclipped...
    clipped = np.array([actor.select_action(observation) for _ in range(200)])
    assert np.abs(clipped).max() <= 1.0 and clipped.dtype == np.float32  # ...env gets clipped.


def test_scaled_actions_map_onto_the_spec_bounds():
    nets = networks.make_networks(1, 2, (4,), initial_log_std=-1.0)
    params, _ = networks.init_params(nets, jax.random.PRNGKey(0))
    np.testing.assert_array_equal(params['~']['log_std'], [-1.0, -1.0])
    act_spec = specs.BoundedArray((2,), np.float64, [-0.5, 0.0], [0.5, 4.0])
    actor = trpo_actor.TRPOActor(jax.device_get(params), None, specs.Array((1,), np.float64), act_spec,
                                 scale_actions=True)
    np.testing.assert_allclose(actor.clip(np.array([0.0, 0.0])), [0.0, 2.0])
    np.testing.assert_allclose(actor.clip(np.array([0.5, -1.0])), [0.25, 0.0])
    np.testing.assert_allclose(actor.clip(np.array([3.0, 2.0])), [0.5, 4.0])  # Clipped to [-1, 1] first.
    plain = trpo_actor.TRPOActor(jax.device_get(params), None, specs.Array((1,), np.float64), act_spec)
    np.testing.assert_allclose(plain.clip(np.array([0.25, 3.0])), [0.25, 3.0])


def test_actor_rejects_discrete_actions():
    nets = networks.make_networks(2, 1, (8,))
    params, _ = networks.init_params(nets, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match='BoundedArray'):
        trpo_actor.TRPOActor(params, None, specs.Array((2,), np.float32),
                             specs.DiscreteArray(3), deterministic=True)


def test_config_validation_names_argument():
    with pytest.raises(ValueError, match='`max_kl` must be positive, got -1'):
        trpo_config.TRPOConfig(max_kl=-1)
    with pytest.raises(ValueError, match='`gae_lambda` must be in'):
        trpo_config.TRPOConfig(gae_lambda=1.5)
    assert dataclasses.asdict(trpo_config.TRPOConfig())['timesteps_per_batch'] == 1024
