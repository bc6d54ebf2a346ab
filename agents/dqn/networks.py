"""DQN Q-network: an MLP from flat state features to one value per action."""

import dataclasses
from typing import Sequence, Tuple

import haiku as hk
import jax
import jax.numpy as jnp

HIDDEN_NAME = 'hidden_{}'
OUTPUT_NAME = 'q_values'


@dataclasses.dataclass(frozen=True)
class DQNNetworks:
    """`q.apply(params, features) -> (batch, num_actions)`."""
    q: hk.Transformed
    feature_size: int
    num_actions: int
    hidden_sizes: Tuple[int, ...]


def make_networks(feature_size: int, num_actions: int,
                  hidden_sizes: Sequence[int] = (64, 64)) -> DQNNetworks:
    hidden_sizes = tuple(hidden_sizes)

    def q_fn(features):  # (batch, feature_size)
        x = features
        for i, size in enumerate(hidden_sizes):
            x = jax.nn.relu(hk.Linear(size, name=HIDDEN_NAME.format(i))(x))
        return hk.Linear(num_actions, name=OUTPUT_NAME)(x)  # (batch, num_actions)

    return DQNNetworks(q=hk.without_apply_rng(hk.transform(q_fn)), feature_size=feature_size,
                       num_actions=num_actions, hidden_sizes=hidden_sizes)


def init_params(networks: DQNNetworks, key: jax.Array):
    return networks.q.init(key, jnp.zeros((1, networks.feature_size), jnp.float32))
