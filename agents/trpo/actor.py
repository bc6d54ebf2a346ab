"""Numpy TRPO actor: the Gaussian MLP policy's forward pass without jax.

Acting runs every environment step, and a jitted forward pass costs ~10x a numpy one
for these small MLPs, so the actor copies the policy parameters into numpy once per
update (`set_variables`) and samples with a seeded `np.random.Generator`.
Observations are normalized with `agents.running_stats.normalize`, the same function
the learner uses, so both see identical inputs.
"""

from typing import Any, Mapping, Optional

import dm_env
import numpy as np

from agents import core
from agents import numpy_networks
from agents import observations as observations_lib
from agents import running_stats
from agents.trpo import networks as trpo_networks


def normalize_or_cast(x: np.ndarray,
                      normalizer: Optional[running_stats.NormalizerParams]) -> np.ndarray:
    """Normalizes with `normalizer`, or just casts to float32 when it is None."""
    if normalizer is None:
        return np.asarray(x, np.float32)
    return running_stats.normalize(x, normalizer)


class NumpyGaussianPolicy:
    """The policy of `trpo.networks.make_networks` evaluated in numpy."""

    def __init__(self, policy_params: Mapping[str, Any]):
        num_hidden = sum(1 for name in policy_params if name.startswith('hidden_'))
        names = [trpo_networks.HIDDEN_NAME.format(i) for i in range(num_hidden)]
        self.layers = numpy_networks.layers_from_params(
            policy_params, names + [trpo_networks.MEAN_NAME])
        self.log_std = np.array(policy_params['~'][trpo_networks.LOG_STD_NAME], np.float32)
        self.std = np.exp(self.log_std)

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """Action means for normalized `obs`, shape (..., obs) -> (..., act)."""
        return numpy_networks.mlp_forward(self.layers, obs, np.tanh)


class TRPOActor(core.Actor):
    """Samples (or, if `deterministic`, takes the mean of) the Gaussian policy.

    `select_action` clips to the action spec as Baselines does when stepping the
    environment; `sample` returns the unclipped action, which rollouts store so the
    learner's log-probabilities match what was sampled. With `scale_actions` the policy
    acts in [-1, 1] per dimension, which `clip` maps linearly onto the spec's bounds.
    """

    def __init__(self, policy_params: Mapping[str, Any],
                 normalizer: Optional[running_stats.NormalizerParams],
                 observation_spec: Any, action_spec: Any, seed: int = 0,
                 deterministic: bool = False,
                 variable_source: Optional[core.VariableSource] = None,
                 scale_actions: bool = False):
        if not core.is_bounded_continuous(action_spec):
            raise ValueError(f'`action_spec` must be a float BoundedArray, got {action_spec!r}')
        self._keys = observations_lib.observation_keys(observation_spec)
        self._action_spec = action_spec
        self._minimum = np.broadcast_to(action_spec.minimum, action_spec.shape).astype(np.float32)
        self._maximum = np.broadcast_to(action_spec.maximum, action_spec.shape).astype(np.float32)
        self._scale_actions = scale_actions
        self._centre = (self._maximum + self._minimum) / 2
        self._half_range = (self._maximum - self._minimum) / 2
        self._rng = np.random.default_rng(seed)
        self._deterministic = deterministic
        self._variable_source = variable_source
        self.set_variables(policy_params, normalizer)

    @property
    def rng(self) -> np.random.Generator:
        """The action noise's generator (a training checkpoint saves its state)."""
        return self._rng

    def set_variables(self, policy_params: Mapping[str, Any],
                      normalizer: Optional[running_stats.NormalizerParams]) -> None:
        self._policy = NumpyGaussianPolicy(policy_params)
        self._normalizer = normalizer

    def sample(self, observation: Any) -> np.ndarray:
        """Unclipped action for a dm_env observation (flat float32, spec shape)."""
        obs = normalize_or_cast(observations_lib.flatten_observation(observation, self._keys),
                                self._normalizer)
        return self.sample_around(self._policy.mean(obs))

    def means(self, observations: np.ndarray) -> np.ndarray:
        """The policy's means for K flat observations at once, (K, obs) -> (K, act): one forward pass
        serves K environments (`agents.trpo.vector_rollout`)."""
        return self._policy.mean(normalize_or_cast(observations, self._normalizer))

    def sample_around(self, mean: np.ndarray) -> np.ndarray:
        """An unclipped action for one state whose policy mean is `mean`, with this actor's noise."""
        if self._deterministic:
            action = mean
        else:
            action = mean + self._policy.std * self._rng.standard_normal(mean.shape, np.float32)
        return action.reshape(self._action_spec.shape)

    def clip(self, action: np.ndarray) -> np.ndarray:
        """The environment action for a policy sample: clipped to the bounds (and scaled onto them)."""
        if self._scale_actions:
            action = self._centre + self._half_range * np.clip(action, -1., 1.)
            return action.astype(self._action_spec.dtype)
        return np.clip(action, self._minimum, self._maximum).astype(self._action_spec.dtype)

    def select_action(self, observation: Any) -> np.ndarray:
        return self.clip(self.sample(observation))

    def observe_first(self, timestep: dm_env.TimeStep) -> None:
        del timestep  # Unused: TRPO actors are stateless.

    def observe(self, action: Any, next_timestep: dm_env.TimeStep) -> None:
        del action, next_timestep  # Unused: rollouts are recorded by workers.

    def update(self, wait: bool = False) -> None:
        """Copies the latest policy and normalizer from the variable source, if any."""
        del wait  # Unused: the source is local, variables are always fresh.
        if self._variable_source is not None:
            policy_params, normalizer = self._variable_source.get_variables(
                ['policy', 'normalizer'])
            self.set_variables(policy_params, normalizer)
