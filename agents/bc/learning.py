"""Fits TRPO's networks to demonstrations: the policy's mean to the demonstrator's actions, the value
function to the returns that followed.

A policy that starts where a demonstrator acts starts TRPO in the demonstrator's way of solving the
task (Rajeswaran et al., 2018, "Learning Complex Dexterous Manipulation with Deep Reinforcement
Learning and Demonstrations": behaviour cloning, then a natural policy gradient). The value function is
fitted too, so that the first TRPO updates see advantages of the cloned policy, not of random weights.

Both fits are Adam on a mean squared error over shuffled minibatches, in one jitted step each. Fitting
the mean by squared error is maximum likelihood for a Gaussian of fixed standard deviation: the
policy's `log_std` is left as it was, so that TRPO explores around the clone as it would around any
policy it starts from.
"""

import dataclasses
from typing import Dict, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from agents.trpo import networks as trpo_networks
from tasks.shared import configs


@dataclasses.dataclass(frozen=True)
class CloningConfig:
    """How long and how fast the fits run (our choices: a few thousand Adam steps fit a 64x64 MLP
    to some ten thousand samples)."""
    # Adam steps of each fit, and the minibatch each step draws.
    policy_steps: int = 4000
    value_steps: int = 2000
    minibatch_size: int = 256
    learning_rate: float = 1e-3

    FIELD_BOUNDS = dict(policy_steps=configs.at_least(0), value_steps=configs.at_least(0),
                        minibatch_size=configs.COUNT, learning_rate=configs.POSITIVE)

    def __post_init__(self):
        configs.check_fields(self)


class Demonstrations(NamedTuple):
    """N demonstrated steps, as the TRPO networks see them (leading axis N)."""
    observations: np.ndarray  # (N, obs) normalized as the policy will see them.
    actions: np.ndarray  # (N, act) in the policy's action space (before clipping or scaling).
    returns: np.ndarray  # (N,) discounted return from each step to its episode's end.
    value_extras: Optional[np.ndarray] = None  # (N, k) what the value sees after the observation.


def _minibatch_fit(loss_fn, params, arrays, steps: int, config: CloningConfig, key: jax.Array):
    """`steps` Adam steps on `loss_fn(params, *minibatch)`; returns the params and each step's loss."""
    optimizer = optax.adam(config.learning_rate)
    size = len(arrays[0])
    batch = min(config.minibatch_size, size)

    @jax.jit
    def step(carry, key_t):
        params_t, opt_state = carry
        index = jax.random.choice(key_t, size, (batch,), replace=False)
        loss, grads = jax.value_and_grad(loss_fn)(params_t, *(a[index] for a in arrays))
        updates, opt_state = optimizer.update(grads, opt_state, params_t)
        return (optax.apply_updates(params_t, updates), opt_state), loss

    carry = (params, optimizer.init(params))
    arrays = tuple(jnp.asarray(a) for a in arrays)
    carry, losses = jax.lax.scan(step, carry, jax.random.split(key, steps))
    return carry[0], np.asarray(losses)


def clone(networks: trpo_networks.TRPONetworks, policy_params, value_params, demonstrations: Demonstrations,
          config: CloningConfig = CloningConfig(), seed: int = 0) -> Tuple[dict, dict, Dict[str, float]]:
    """Returns (policy_params, value_params, figures) fitted to `demonstrations`.

    The figures are each fit's mean squared error over all the demonstrations, before and after.
    """
    observations = np.asarray(demonstrations.observations, np.float32)
    actions = np.asarray(demonstrations.actions, np.float32)
    returns = np.asarray(demonstrations.returns, np.float32)
    if not (len(observations) == len(actions) == len(returns)) or not len(observations):
        raise ValueError(f'demonstrations need as many observations, actions and returns, and at least one: '
                         f'got {len(observations)}, {len(actions)} and {len(returns)}')
    if observations.shape[1] != networks.observation_size or actions.shape[1] != networks.action_size:
        raise ValueError(f'demonstrations of {observations.shape[1]} observations and {actions.shape[1]} '
                         f'actions do not fit networks of {networks.observation_size} and {networks.action_size}')
    value_inputs = observations
    if networks.value_extra_inputs:
        if demonstrations.value_extras is None:
            raise ValueError(f'the value function sees {networks.value_extra_inputs} inputs after the '
                             'observation: the demonstrations need value_extras')
        value_inputs = np.concatenate([observations, demonstrations.value_extras], axis=1).astype(np.float32)

    def policy_loss(params, obs, act):
        mean, _ = networks.policy.apply(params, obs)
        return jnp.mean(jnp.sum(jnp.square(mean - act), axis=-1))

    def value_loss(params, inputs, ret):
        return jnp.mean(jnp.square(networks.value.apply(params, inputs) - ret))

    figures = {'policy_mse_before': float(policy_loss(policy_params, observations, actions)),
               'value_mse_before': float(value_loss(value_params, value_inputs, returns))}
    policy_key, value_key = jax.random.split(jax.random.PRNGKey(seed))
    if config.policy_steps:
        policy_params, _ = _minibatch_fit(policy_loss, policy_params, (observations, actions),
                                          config.policy_steps, config, policy_key)
    if config.value_steps:
        value_params, _ = _minibatch_fit(value_loss, value_params, (value_inputs, returns),
                                         config.value_steps, config, value_key)
    figures.update(policy_mse_after=float(policy_loss(policy_params, observations, actions)),
                   value_mse_after=float(value_loss(value_params, value_inputs, returns)))
    return jax.device_get(policy_params), jax.device_get(value_params), figures
