"""A simple actor-environment loop that also times agent vs environment."""

import time
from typing import Any, Callable, Dict, Optional

import dm_env
import numpy as np

from agents import core


class Counter:
    """Counts things (steps, episodes) across loops; a plain dict of floats."""

    def __init__(self):
        self._counts: Dict[str, float] = {}

    def increment(self, **deltas: float) -> Dict[str, float]:
        for key, delta in deltas.items():
            self._counts[key] = self._counts.get(key, 0) + delta
        return self.get_counts()

    def get_counts(self) -> Dict[str, float]:
        return dict(self._counts)


class EnvironmentLoop:
    """Runs `actor` in `environment` episode by episode (see `agents.core`).

    Besides returns it measures where the time goes: `actor_seconds` is spent in the
    actor's `observe_first/select_action/observe/update` (for DQN that includes
    learning), `environment_seconds` in `environment.reset/step`.
    """

    def __init__(self, environment: dm_env.Environment, actor: core.Actor,
                 counter: Optional[Counter] = None, logger: Optional[Any] = None,
                 should_update: bool = True):
        self._environment = environment
        self._actor = actor
        self._counter = counter if counter is not None else Counter()
        self._logger = logger
        self._should_update = should_update

    def run_episode(self) -> Dict[str, Any]:
        """Runs one episode and returns its figures (also written to the logger)."""
        start = time.perf_counter()
        actor_seconds = 0.0
        environment_seconds = 0.0
        episode_steps = 0
        episode_return = 0.0

        t = time.perf_counter()
        timestep = self._environment.reset()
        environment_seconds += time.perf_counter() - t
        t = time.perf_counter()
        self._actor.observe_first(timestep)
        actor_seconds += time.perf_counter() - t

        while not timestep.last():
            t = time.perf_counter()
            action = self._actor.select_action(timestep.observation)
            actor_seconds += time.perf_counter() - t

            t = time.perf_counter()
            timestep = self._environment.step(action)
            environment_seconds += time.perf_counter() - t

            t = time.perf_counter()
            self._actor.observe(action, next_timestep=timestep)
            if self._should_update:
                self._actor.update()
            actor_seconds += time.perf_counter() - t

            episode_steps += 1
            if timestep.reward is not None:
                episode_return += float(np.sum(timestep.reward))

        counts = self._counter.increment(episodes=1, steps=episode_steps)
        wall = time.perf_counter() - start
        result = dict(counts)
        result.update({
            'episode_length': episode_steps,
            'episode_return': episode_return,
            'terminated': bool(timestep.discount is not None and np.all(timestep.discount == 0)),
            'steps_per_second': episode_steps / wall if wall > 0 else float('inf'),
            'actor_seconds': actor_seconds,
            'environment_seconds': environment_seconds,
            'episode_seconds': wall,
        })
        if self._logger is not None:
            self._logger.write(result)
        return result

    def run(self, num_episodes: Optional[int] = None, num_steps: Optional[int] = None,
            callback: Optional[Callable[[Dict[str, Any]], None]] = None) -> int:
        """Runs whole episodes until `num_episodes` or at least `num_steps` steps.

        Give at most one of the two; with neither it runs forever.

        Args:
          num_episodes: episodes to run.
          num_steps: steps to run (the last episode is finished, so may overshoot).
          callback: called with each episode's result dict.

        Returns:
          The number of steps taken.
        """
        if num_episodes is not None and num_steps is not None:
            raise ValueError('give `num_episodes` or `num_steps`, not both: '
                             f'num_episodes={num_episodes!r}, num_steps={num_steps!r}')
        for name, value in (('num_episodes', num_episodes), ('num_steps', num_steps)):
            if value is not None and value < 0:
                raise ValueError(f'`{name}` must be non-negative, got {value!r}')
        episodes = steps = 0
        while ((num_episodes is None or episodes < num_episodes)
               and (num_steps is None or steps < num_steps)):
            result = self.run_episode()
            episodes += 1
            steps += result['episode_length']
            if callback is not None:
                callback(result)
        return steps
