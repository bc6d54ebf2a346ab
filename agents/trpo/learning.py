"""TRPO learner: one jitted update = GAE + natural-gradient policy step + value fit.

Baselines' trpo_mpi update, in one `jax.jit` compiled once for the fixed batch size:
  1. GAE advantages and TD(lambda) returns from the values of the pre-update
     normalizer's observations (Baselines uses the values predicted during rollout).
  2. Policy: g = grad surrogate; x = CG(F, g) with F the damped Fisher on every k-th
     sample; full step x / sqrt(x.F x / (2 max_kl)); line search over 1, 1/2, ... of it,
     keeping the first step with KL <= 1.5 max_kl and a non-negative surrogate change,
     else keeping the old parameters. All candidates are evaluated in one vmap, which
     picks exactly the step Baselines' sequential loop would.
  3. Value function: Adam on mean squared error to the returns, shuffled minibatches,
     several epochs.
"""

from typing import Dict, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from agents.trpo import config as trpo_config
from agents.trpo import losses
from agents.trpo import networks as trpo_networks


class TrainingState(NamedTuple):
    """Everything the learner updates."""
    policy_params: dict
    value_params: dict
    value_opt_state: optax.OptState
    key: jax.Array
    num_updates: jax.Array  # int32 scalar.


class LearnerInputs(NamedTuple):
    """One batch of T transitions as the learner consumes it (leading axis T)."""
    observations: jnp.ndarray  # (T, obs) normalized with the normalizer used to act.
    next_observations: jnp.ndarray  # (T, obs) successors, same normalizer.
    update_observations: jnp.ndarray  # (T, obs) normalized with the updated normalizer.
    actions: jnp.ndarray  # (T, act) unclipped Gaussian samples.
    rewards: jnp.ndarray  # (T,)
    discounts: jnp.ndarray  # (T,) environment discounts (0 at terminations).
    ends: jnp.ndarray  # (T,) 1 where an episode or rollout segment ends after t.
    # (T, k) what the value function sees after each observation and successor (the time left,
    # `TRPOConfig.value_time_limit`); None where it sees the observation alone.
    value_extras: Optional[jnp.ndarray] = None
    next_value_extras: Optional[jnp.ndarray] = None


class TRPOLearner:
    """Holds the `TrainingState` and the jitted update."""

    def __init__(self, networks: trpo_networks.TRPONetworks,
                 config: trpo_config.TRPOConfig, key: jax.Array):
        self._networks = networks
        self._config = config
        self._optimizer = optax.adam(config.value_learning_rate)
        init_key, state_key = jax.random.split(key)
        policy_params, value_params = trpo_networks.init_params(networks, init_key)
        self.state = TrainingState(
            policy_params=policy_params, value_params=value_params,
            value_opt_state=self._optimizer.init(value_params), key=state_key,
            num_updates=jnp.zeros((), jnp.int32))
        self.num_traces = 0  # Incremented each time `_update` is traced (tests).
        self._update = jax.jit(self._update_fn)

    def update(self, inputs: LearnerInputs) -> Dict[str, float]:
        """Applies one update in place; returns float metrics."""
        self.state, metrics = self._update(self.state, inputs)
        return {k: float(v) for k, v in jax.device_get(metrics).items()}

    def values(self, observations: np.ndarray) -> np.ndarray:
        """V under the current value params: normalized observations, then any value extras."""
        return np.asarray(self._networks.value.apply(self.state.value_params, observations))

    def _update_fn(self, state: TrainingState, inputs: LearnerInputs):
        self.num_traces += 1  # Python side effect: runs only while tracing.
        config = self._config
        value_apply = self._networks.value.apply

        # 1. Advantages and returns (values from the acting normalizer).
        v_tm1 = value_apply(state.value_params, _value_input(inputs.observations, inputs.value_extras))
        v_t = value_apply(state.value_params,
                          _value_input(inputs.next_observations, inputs.next_value_extras))
        advantages = losses.generalized_advantage_estimation(
            inputs.rewards, config.discount * inputs.discounts, config.gae_lambda,
            v_tm1, v_t, inputs.ends)
        returns = advantages + v_tm1  # Baselines' `tdlamret`.
        if config.standardize_advantages:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

        # 2. Policy step.
        obs = inputs.update_observations
        policy_params, policy_metrics = policy_step(
            self._networks.policy.apply, config, state.policy_params, obs,
            inputs.actions, advantages)

        # 3. Value fit.
        key, value_key = jax.random.split(state.key)
        value_obs = _value_input(obs, inputs.value_extras)
        value_loss_before = jnp.mean(jnp.square(value_apply(state.value_params, value_obs) - returns))
        value_params, value_opt_state = self._fit_value(
            state.value_params, state.value_opt_state, value_obs, returns, value_key)
        value_loss = jnp.mean(jnp.square(value_apply(value_params, value_obs) - returns))

        metrics = dict(policy_metrics)
        metrics.update(
            value_loss_before=value_loss_before, value_loss=value_loss,
            explained_variance=1.0 - jnp.var(returns - v_tm1) / (jnp.var(returns) + 1e-8),
            mean_return_target=returns.mean())
        new_state = TrainingState(policy_params, value_params, value_opt_state, key,
                                  state.num_updates + 1)
        return new_state, metrics

    def _fit_value(self, params, opt_state, obs, returns, key):
        config = self._config
        batch_size = obs.shape[0]
        num_minibatches = batch_size // config.value_minibatch_size  # Drop partial batch.

        def loss_fn(p, mb_obs, mb_returns):
            return jnp.mean(jnp.square(self._networks.value.apply(p, mb_obs) - mb_returns))

        def epoch(carry, epoch_key):
            perm = jax.random.permutation(epoch_key, batch_size)
            idx = perm[:num_minibatches * config.value_minibatch_size].reshape(
                num_minibatches, config.value_minibatch_size)

            def minibatch(carry, mb_idx):
                p, s = carry
                grads = jax.grad(loss_fn)(p, obs[mb_idx], returns[mb_idx])
                updates, s = self._optimizer.update(grads, s, p)
                return (optax.apply_updates(p, updates), s), None

            carry, _ = jax.lax.scan(minibatch, carry, idx)
            return carry, None

        (params, opt_state), _ = jax.lax.scan(
            epoch, (params, opt_state), jax.random.split(key, config.value_epochs))
        return params, opt_state


def _value_input(observations, extras):
    return observations if extras is None else jnp.concatenate([observations, extras], axis=-1)


def policy_step(policy_apply, config: trpo_config.TRPOConfig, params, obs, actions,
                advantages):
    """One TRPO policy step (pure; see module docstring). Returns (params, metrics)."""
    flat, unravel = ravel_pytree(params)
    old_mean, old_log_std = jax.lax.stop_gradient(policy_apply(params, obs))
    old_log_prob = trpo_networks.gaussian_log_prob(old_mean, old_log_std, actions)

    def gain(flat_params):
        return losses.surrogate(policy_apply, unravel(flat_params), obs, actions, advantages,
                                old_log_prob, config.entropy_coeff)

    def kl(flat_params, sub=1):
        return losses.mean_kl(policy_apply, unravel(flat_params), obs[::sub],
                              old_mean[::sub], old_log_std[::sub])

    gain_before, g = jax.value_and_grad(gain)(flat)
    fvp = lambda v: losses.fisher_vector_product(  # pylint: disable=g-long-lambda
        lambda p: kl(p, config.fisher_subsample), flat, v, config.cg_damping)
    step_dir = losses.conjugate_gradient(fvp, g, config.cg_iters)
    shs = 0.5 * jnp.dot(step_dir, fvp(step_dir))
    full_step = step_dir / jnp.sqrt(shs / config.max_kl)
    expected_improvement = jnp.dot(g, full_step)

    step_sizes = 0.5 ** jnp.arange(config.line_search_steps, dtype=flat.dtype)
    candidates = flat[None] + step_sizes[:, None] * full_step[None]
    gains, kls = jax.vmap(lambda p: (gain(p), kl(p)))(candidates)
    index, accepted = losses.line_search_acceptance(
        gains, kls, gain_before, config.max_kl, config.line_search_kl_factor)
    accepted = accepted & jnp.any(g != 0)  # Baselines skips the step on a zero gradient.
    new_flat = jnp.where(accepted, candidates[index], flat)

    _, new_log_std = policy_apply(unravel(new_flat), obs[:1])
    metrics = dict(
        mean_kl=jnp.where(accepted, kls[index], 0.0),
        surrogate_before=gain_before,
        surrogate_improvement=jnp.where(accepted, gains[index] - gain_before, 0.0),
        expected_improvement=expected_improvement,
        line_search_steps=jnp.where(accepted, index + 1, config.line_search_steps),
        step_accepted=accepted.astype(jnp.float32),
        entropy=jnp.mean(trpo_networks.gaussian_entropy(new_log_std)),
        policy_grad_norm=jnp.linalg.norm(g))
    return unravel(new_flat), metrics
