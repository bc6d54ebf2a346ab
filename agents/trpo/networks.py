"""TRPO networks: Gaussian MLP policy and value MLP (Baselines' `MlpPolicy`).

Both take *normalized* observations (see `agents.running_stats`). The policy's log
std is a state-independent parameter initialized to 0 (or `initial_log_std`); the mean head is initialized
with small weights (normc 0.01) so the initial policy is nearly state-independent.
"""

import dataclasses
import math
from typing import Sequence, Tuple

import haiku as hk
import jax
import jax.numpy as jnp

HIDDEN_NAME = 'hidden_{}'  # Haiku module name of hidden layer i.
MEAN_NAME = 'mean'
VALUE_NAME = 'value'
LOG_STD_NAME = 'log_std'  # Lives under the top-level '~' module.


def normc_initializer(std: float = 1.0) -> hk.initializers.Initializer:
    """Baselines' `normc_initializer`: Gaussian columns rescaled to norm `std`."""

    def init(shape, dtype):
        w = jax.random.normal(hk.next_rng_key(), shape, jnp.float32)
        w = w * std / jnp.sqrt(jnp.sum(jnp.square(w), axis=0, keepdims=True))
        return w.astype(dtype)

    return init


def _torso(x: jnp.ndarray, hidden_sizes: Sequence[int]) -> jnp.ndarray:
    for i, size in enumerate(hidden_sizes):
        x = jnp.tanh(hk.Linear(size, w_init=normc_initializer(1.0),
                               name=HIDDEN_NAME.format(i))(x))
    return x


@dataclasses.dataclass(frozen=True)
class TRPONetworks:
    """Pure haiku transforms; `policy.apply(params, obs) -> (mean, log_std)`."""
    policy: hk.Transformed
    value: hk.Transformed  # value.apply(params, obs) -> (batch,)
    observation_size: int
    action_size: int
    hidden_sizes: Tuple[int, ...]
    value_extra_inputs: int = 0  # Inputs the value function sees after the observation.


def make_networks(observation_size: int, action_size: int,
                  hidden_sizes: Sequence[int] = (64, 64), initial_log_std: float = 0.0,
                  value_extra_inputs: int = 0) -> TRPONetworks:
    """Builds the policy and value transforms for flat observations and actions.

    The value function's input is the observation followed by `value_extra_inputs` more numbers
    (the time left, with `TRPOConfig.value_time_limit`).
    """
    hidden_sizes = tuple(hidden_sizes)

    def policy_fn(obs):  # obs: (batch, observation_size)
        x = _torso(obs, hidden_sizes)
        mean = hk.Linear(action_size, w_init=normc_initializer(0.01), name=MEAN_NAME)(x)
        log_std = hk.get_parameter(LOG_STD_NAME, (action_size,),
                                   init=hk.initializers.Constant(initial_log_std))
        return mean, jnp.broadcast_to(log_std, mean.shape)  # (batch, action_size) each

    def value_fn(obs):
        x = _torso(obs, hidden_sizes)
        return hk.Linear(1, w_init=normc_initializer(1.0), name=VALUE_NAME)(x)[..., 0]

    return TRPONetworks(
        policy=hk.without_apply_rng(hk.transform(policy_fn)),
        value=hk.without_apply_rng(hk.transform(value_fn)),
        observation_size=observation_size, action_size=action_size,
        hidden_sizes=hidden_sizes, value_extra_inputs=value_extra_inputs)


def init_params(networks: TRPONetworks, key: jax.Array):
    """Returns (policy_params, value_params)."""
    policy_key, value_key = jax.random.split(key)
    dummy = jnp.zeros((1, networks.observation_size), jnp.float32)
    value_dummy = jnp.zeros((1, networks.observation_size + networks.value_extra_inputs), jnp.float32)
    return (networks.policy.init(policy_key, dummy), networks.value.init(value_key, value_dummy))


# Diagonal Gaussian helpers; the action axis is the last one and is summed over.

def gaussian_sample(key: jax.Array, mean: jnp.ndarray, log_std: jnp.ndarray) -> jnp.ndarray:
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)


def gaussian_log_prob(mean: jnp.ndarray, log_std: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    z = (x - mean) * jnp.exp(-log_std)
    return -0.5 * jnp.sum(jnp.square(z), -1) - jnp.sum(log_std, -1) - (
        0.5 * math.log(2.0 * math.pi) * x.shape[-1])


def gaussian_kl(mean0, log_std0, mean1, log_std1) -> jnp.ndarray:
    """KL(N0 || N1) between diagonal Gaussians (Baselines `DiagGaussianPd.kl`)."""
    return jnp.sum(log_std1 - log_std0 + (jnp.exp(2.0 * log_std0) + jnp.square(mean0 - mean1))
                   / (2.0 * jnp.exp(2.0 * log_std1)) - 0.5, -1)


def gaussian_entropy(log_std: jnp.ndarray) -> jnp.ndarray:
    return jnp.sum(log_std + 0.5 * math.log(2.0 * math.pi * math.e), -1)
