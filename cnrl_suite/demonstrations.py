"""A scripted concept's successful episodes in its own task: the demonstrations a learned concept is
cloned from (`agents.bc`).

Only successful episodes are kept: a demonstrator's failures are not what the clone should do. Each
step keeps the flat observation the learned policy sees, the action the controller sent, the reward
and the step's index in its episode (the value function's time input).
"""

import dataclasses

import numpy as np

from agents import checkpointing
from agents import observations as observations_lib
from tasks.shared.concept import Outcome


@dataclasses.dataclass(frozen=True)
class Demonstrations:
    """The steps of a demonstrator's successful episodes, in order (leading axis: steps)."""
    observations: np.ndarray  # (N, obs) flat float32 observations.
    actions: np.ndarray  # (N, act) environment actions, as the controller sent them.
    rewards: np.ndarray  # (N,) reward after each action.
    steps: np.ndarray  # (N,) the step's index in its episode, from 0.
    episodes_run: int  # Episodes the demonstrator ran, successful or not.

    @property
    def episodes(self) -> int:
        """Successful episodes kept."""
        return int(np.sum(self.steps == 0))

    def episode_starts(self) -> np.ndarray:
        """Index of each kept episode's first step."""
        return np.flatnonzero(self.steps == 0)

    def returns(self, discount: float) -> np.ndarray:
        """(N,) the discounted return from each step to its episode's end: every kept episode ends in
        success, a termination, so nothing is bootstrapped. Summed in float64 (rlax's
        `discounted_returns` sums in float32: the clones in docs/experiments.md were fitted to these)."""
        out = np.zeros(len(self.rewards), np.float64)
        ends = list(self.episode_starts()[1:]) + [len(self.rewards)]
        for start, end in zip(self.episode_starts(), ends):
            running = 0.0
            for t in range(end - 1, start - 1, -1):
                running = self.rewards[t] + discount * running
                out[t] = running
        return out.astype(np.float32)

    def save(self, path: str) -> None:
        """Writes the arrays to `path` (npz), atomically."""
        checkpointing.write_atomically(path, lambda f: np.savez(
            f, observations=self.observations, actions=self.actions, rewards=self.rewards, steps=self.steps,
            episodes_run=self.episodes_run))

    @classmethod
    def load(cls, path: str) -> 'Demonstrations':
        with np.load(path) as data:
            return cls(observations=data['observations'], actions=data['actions'], rewards=data['rewards'],
                       steps=data['steps'], episodes_run=int(data['episodes_run']))


def record(environment, controller, episodes: int) -> Demonstrations:
    """Runs `controller` (a scripted concept: `reset(world)`, `action = controller(world)`) for
    `episodes` episodes of `environment` (the concept's task) and keeps the successful ones."""
    if episodes < 1:
        raise ValueError(f'`episodes` must be at least 1, got {episodes!r}')
    keys = observations_lib.observation_keys(environment.observation_spec())
    kept = {'observations': [], 'actions': [], 'rewards': [], 'steps': []}
    for _ in range(episodes):
        timestep = environment.reset()
        world = environment.task.world_state
        controller.reset(world)
        episode = {name: [] for name in kept}
        while not timestep.last():
            observation = observations_lib.flatten_observation(timestep.observation, keys)
            action = np.asarray(controller(environment.task.world_state), np.float32)
            timestep = environment.step(action)
            episode['observations'].append(observation)
            episode['actions'].append(action)
            episode['rewards'].append(float(timestep.reward))
            episode['steps'].append(len(episode['steps']))
        if environment.task.outcome is Outcome.SUCCESS:
            for name in kept:
                kept[name].extend(episode[name])
    if not kept['steps']:
        raise ValueError(f'the demonstrator succeeded in none of {episodes} episodes: nothing to clone')
    return Demonstrations(observations=np.asarray(kept['observations'], np.float32),
                          actions=np.asarray(kept['actions'], np.float32),
                          rewards=np.asarray(kept['rewards'], np.float32),
                          steps=np.asarray(kept['steps'], np.int32), episodes_run=episodes)
