"""Tiny abstract interfaces that agents plug into, as in Acme.

The loop these interfaces serve::

    timestep = environment.reset()
    actor.observe_first(timestep)
    while not timestep.last():
        action = actor.select_action(timestep.observation)
        timestep = environment.step(action)
        actor.observe(action, next_timestep=timestep)
        actor.update()          # Pull fresh variables / run a learner step.

A learner is driven separately (``learner.step()``) and publishes its parameters
through ``VariableSource.get_variables``; actors copy them when they ``update``.
"""

import abc
from typing import Any, List, NamedTuple, Optional, Sequence

import dm_env
from dm_env import specs


class EnvironmentSpec(NamedTuple):
    """The four specs of a `dm_env.Environment`, bundled so agents need no env."""
    observations: Any
    actions: Any
    rewards: Any
    discounts: Any


def make_environment_spec(environment: dm_env.Environment) -> EnvironmentSpec:
    """Reads the specs of `environment` into an `EnvironmentSpec`."""
    return EnvironmentSpec(
        observations=environment.observation_spec(),
        actions=environment.action_spec(),
        rewards=environment.reward_spec(),
        discounts=environment.discount_spec())


class Actor(abc.ABC):
    """Interface for an agent that acts in an environment (see module docstring)."""

    @abc.abstractmethod
    def select_action(self, observation: Any) -> Any:
        """Samples an action for `observation`."""

    @abc.abstractmethod
    def observe_first(self, timestep: dm_env.TimeStep) -> None:
        """Records the first timestep of an episode."""

    @abc.abstractmethod
    def observe(self, action: Any, next_timestep: dm_env.TimeStep) -> None:
        """Records the `action` taken and the `next_timestep` it led to."""

    @abc.abstractmethod
    def update(self, wait: bool = False) -> None:
        """Refreshes the actor's variables (or runs a learner step for
        single-process agents such as DQN); `wait` blocks for fresh variables."""


class VariableSource(abc.ABC):
    """Something that publishes variables (parameters, normalizer statistics)."""

    @abc.abstractmethod
    def get_variables(self, names: Optional[Sequence[str]] = None) -> List[Any]:
        """Returns the named variables as numpy pytrees, in the order of `names`."""


class Saveable(abc.ABC):
    """An object whose full state can be written to and read from a file."""

    @abc.abstractmethod
    def save(self, path: str) -> None:
        """Writes the state to `path` atomically."""

    @abc.abstractmethod
    def restore(self, path: str) -> None:
        """Replaces the state with the one stored at `path`."""


class Learner(VariableSource):
    """Consumes data and updates parameters, one `step` at a time."""

    @abc.abstractmethod
    def step(self) -> dict:
        """Performs one update and returns its metrics."""


def is_bounded_continuous(spec: Any) -> bool:
    """Whether `spec` is a float `BoundedArray` (the action specs TRPO accepts)."""
    import numpy as np  # Local: keep the module import-light.
    return (isinstance(spec, specs.BoundedArray)
            and np.issubdtype(spec.dtype, np.floating))
