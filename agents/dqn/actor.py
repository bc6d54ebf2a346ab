"""Numpy epsilon-greedy DQN actor that never picks an illegal action.

As for TRPO, acting copies the Q-network into numpy (a jitted call per step would
cost ~10x more). If the observation is a dict with a `legal_actions` entry (1 = legal),
random actions are drawn among legal actions only and the greedy action is the
argmax over legal actions; the remaining entries, in spec order, are the features.
"""

from typing import Any, Callable, Mapping, Optional, Union

import dm_env
from dm_env import specs
import numpy as np

from agents import core
from agents import numpy_networks
from agents import observations as observations_lib
from agents.dqn import networks as dqn_networks

LEGAL_ACTIONS_KEY = observations_lib.LEGAL_ACTIONS_KEY


class ObservationAdapter:
    """Splits dm_env observations into (features, legal-action mask)."""

    def __init__(self, observation_spec: Any, num_actions: int):
        self.num_actions = num_actions
        self.has_mask = (isinstance(observation_spec, Mapping)
                         and LEGAL_ACTIONS_KEY in observation_spec)
        if self.has_mask:
            shape = tuple(observation_spec[LEGAL_ACTIONS_KEY].shape)
            if shape != (num_actions,):
                raise ValueError(f'`{LEGAL_ACTIONS_KEY}` must have shape ({num_actions},), '
                                 f'the spec has {shape}')
        self.keys = observations_lib.observation_keys(observation_spec, (LEGAL_ACTIONS_KEY,))
        self.feature_size = observations_lib.observation_size(observation_spec,
                                                              (LEGAL_ACTIONS_KEY,))
        self._all_legal = np.ones(num_actions, np.float32)

    def features(self, observation: Any) -> np.ndarray:
        return observations_lib.flatten_observation(observation, self.keys)

    def legal(self, observation: Any) -> np.ndarray:
        """float32 {0, 1} mask of shape (num_actions,); all ones without a mask."""
        if not self.has_mask:
            return self._all_legal
        return (np.asarray(observation[LEGAL_ACTIONS_KEY]) > 0).astype(np.float32)


class NumpyQNetwork:
    """`dqn.networks.make_networks`' MLP evaluated in numpy."""

    def __init__(self, params: Mapping[str, Any]):
        num_hidden = sum(1 for name in params if name.startswith('hidden_'))
        names = [dqn_networks.HIDDEN_NAME.format(i) for i in range(num_hidden)]
        self.layers = numpy_networks.layers_from_params(params,
                                                        names + [dqn_networks.OUTPUT_NAME])

    def __call__(self, features: np.ndarray) -> np.ndarray:
        return numpy_networks.mlp_forward(self.layers, features, numpy_networks.relu)


def epsilon_greedy(q_values: np.ndarray, legal: np.ndarray, epsilon: float,
                   rng: np.random.Generator) -> int:
    """Random legal action with probability `epsilon`, else the best legal one.

    Raises:
      ValueError: no action is legal.
    """
    legal_actions = np.flatnonzero(legal > 0)
    if legal_actions.size == 0:
        raise ValueError('no legal action: the `legal_actions` mask is all zeros')
    if epsilon > 0 and rng.random() < epsilon:
        return int(legal_actions[rng.integers(legal_actions.size)])
    return int(legal_actions[np.argmax(q_values[legal_actions])])


class DQNActor(core.Actor):
    """Epsilon-greedy actor over a numpy copy of the Q-network.

    Args:
      q_params: haiku params of the Q-network (numpy or jax arrays).
      observation_spec: the environment's observation spec.
      action_spec: a `DiscreteArray`.
      epsilon: a constant, or a callable returning the current epsilon.
      seed: seeds the exploration RNG.
      variable_source: where `update()` pulls newer 'q' params from, if anywhere.
    """

    def __init__(self, q_params: Mapping[str, Any], observation_spec: Any,
                 action_spec: specs.DiscreteArray,
                 epsilon: Union[float, Callable[[], float]] = 0.0, seed: int = 0,
                 variable_source: Optional[core.VariableSource] = None):
        if not isinstance(action_spec, specs.DiscreteArray):
            raise ValueError(f'`action_spec` must be a DiscreteArray, got {action_spec!r}')
        self.adapter = ObservationAdapter(observation_spec, action_spec.num_values)
        self._action_dtype = action_spec.dtype
        self._epsilon = epsilon if callable(epsilon) else (lambda: epsilon)
        self.rng = np.random.default_rng(seed)
        self._variable_source = variable_source
        self.set_params(q_params)

    def set_params(self, q_params: Mapping[str, Any]) -> None:
        self._q = NumpyQNetwork(q_params)

    def q_values(self, observation: Any) -> np.ndarray:
        return self._q(self.adapter.features(observation))

    def select_action(self, observation: Any):
        action = epsilon_greedy(self.q_values(observation), self.adapter.legal(observation),
                                self._epsilon(), self.rng)
        return self._action_dtype.type(action)

    def observe_first(self, timestep: dm_env.TimeStep) -> None:
        del timestep  # Unused.

    def observe(self, action: Any, next_timestep: dm_env.TimeStep) -> None:
        del action, next_timestep  # Unused.

    def update(self, wait: bool = False) -> None:
        del wait  # Unused: the source is local.
        if self._variable_source is not None:
            self.set_params(self._variable_source.get_variables(['q'])[0])
