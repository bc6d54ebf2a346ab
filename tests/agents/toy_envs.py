"""Small dm_env environments for agent tests (module level, so workers can pickle them)."""

import json

import numpy as np
import dm_env
from dm_env import specs


class PointReach(dm_env.Environment):
    """A 1-D point pushed by its action towards 0; reward -x**2.

    x' = x + 0.1 * a, x0 ~ U(-1, 1). The episode terminates (discount 0) if |x| >= 2 and
    is truncated (discount 1) after `time_limit` steps. Observations are a dict, so
    flattening in spec order is exercised.
    """

    def __init__(self, seed: int, time_limit: int = 50):
        self._rng = np.random.default_rng(seed)
        self._time_limit = time_limit
        self._x = 0.0
        self._t = 0

    def _observation(self):
        return {'position': np.array([self._x], np.float64),
                'time_left': np.array([self._time_limit - self._t], np.float64)}

    def reset(self):
        self._x = float(self._rng.uniform(-1.0, 1.0))
        self._t = 0
        return dm_env.restart(self._observation())

    def step(self, action):
        action = np.asarray(action)
        if action.shape != (1,) or not np.all(np.abs(action) <= 1.0):
            raise ValueError(f'action must be in [-1, 1]^1, got {action!r}')
        self._x = float(self._x + 0.1 * action[0])
        self._t += 1
        reward = -self._x ** 2
        if abs(self._x) >= 2.0:
            return dm_env.termination(reward, self._observation())
        if self._t >= self._time_limit:
            return dm_env.truncation(reward, self._observation())
        return dm_env.transition(reward, self._observation())

    def observation_spec(self):
        return {'position': specs.Array((1,), np.float64, 'position'),
                'time_left': specs.Array((1,), np.float64, 'time_left')}

    def action_spec(self):
        return specs.BoundedArray((1,), np.float32, -1.0, 1.0, 'force')


class MaskedChain(dm_env.Environment):
    """A corridor of `length` cells with legal-action masks and SMDP discounts.

    Start in cell 0; reaching the last cell terminates with reward 1. Actions:
      0 LEFT (illegal in cell 0), 1 RIGHT, 2 JUMP two cells, an option lasting two
      primitive steps, so its discount is gamma**2 (illegal where it would overshoot),
      3 RESTART (back to cell 0), 4 TELEPORT to the goal: never legal; taking it (or
      any illegal action) raises, so an agent that ignores masks fails loudly.
    Every primitive step discounts by `gamma`; after `time_limit` decisions the
    episode is truncated (discount kept). With the defaults (16 cells, 30 decisions)
    a uniformly random legal policy reaches the goal in 3.6% of episodes (4000
    simulated); the shortest path takes 8 decisions (7 jumps and a step).
    """

    NUM_ACTIONS = 5
    LEFT, RIGHT, JUMP, RESTART, TELEPORT = range(5)

    def __init__(self, seed: int = 0, length: int = 16, time_limit: int = 30,
                 gamma: float = 0.98):
        del seed  # Unused: the chain is deterministic.
        self.length = length
        self.time_limit = time_limit
        self.gamma = gamma
        self.position = 0
        self._t = 0

    def legal_actions(self) -> np.ndarray:
        legal = np.ones(self.NUM_ACTIONS, np.float32)
        legal[self.TELEPORT] = 0
        if self.position == 0:
            legal[self.LEFT] = 0
        if self.position + 2 > self.length - 1:
            legal[self.JUMP] = 0
        return legal

    def _observation(self):
        one_hot = np.zeros(self.length, np.float32)
        one_hot[self.position] = 1.0
        return {'position': one_hot, 'legal_actions': self.legal_actions()}

    def reset(self):
        self.position = 0
        self._t = 0
        return dm_env.restart(self._observation())

    def step(self, action):
        action = int(action)
        if not 0 <= action < self.NUM_ACTIONS or not self.legal_actions()[action]:
            raise ValueError(f'illegal action {action} in cell {self.position}')
        steps = 1
        if action == self.LEFT:
            self.position -= 1
        elif action == self.RIGHT:
            self.position += 1
        elif action == self.JUMP:
            self.position += 2
            steps = 2
        elif action == self.RESTART:
            self.position = 0
        self._t += 1
        if self.position == self.length - 1:
            return dm_env.termination(1.0, self._observation())
        discount = self.gamma ** steps
        if self._t >= self.time_limit:
            return dm_env.truncation(0.0, self._observation(), discount)
        return dm_env.transition(0.0, self._observation(), discount)

    def observation_spec(self):
        return {'position': specs.Array((self.length,), np.float32, 'position'),
                'legal_actions': specs.Array((self.NUM_ACTIONS,), np.float32,
                                             'legal_actions')}

    def action_spec(self):
        return specs.DiscreteArray(self.NUM_ACTIONS, name='action')


class Countdown(dm_env.Environment):
    """Reward 1 a step for `time_limit` steps; the observation is noise and does not show the time.

    The return still to come depends on the time alone, so only a value function that is told the
    time left can predict it.
    """

    def __init__(self, seed: int, time_limit: int = 10):
        self._rng = np.random.default_rng(seed)
        self._time_limit = time_limit
        self._t = 0

    def _observation(self):
        return {'noise': self._rng.normal(size=2)}

    def reset(self):
        self._t = 0
        return dm_env.restart(self._observation())

    def step(self, action):
        del action  # Unused: nothing the agent does changes the reward.
        self._t += 1
        if self._t >= self._time_limit:
            return dm_env.truncation(1.0, self._observation())
        return dm_env.transition(1.0, self._observation())

    def observation_spec(self):
        return {'noise': specs.Array((2,), np.float64, 'noise')}

    def action_spec(self):
        return specs.BoundedArray((1,), np.float32, -1.0, 1.0, 'force')


class DyingPointReach(PointReach):
    """A PointReach whose process exits at its fourth step when built from one of `die_seeds`: a
    rollout worker whose machine goes away mid-batch."""

    def __init__(self, seed: int, die_seeds=(), time_limit: int = 7):
        super().__init__(seed, time_limit)
        self._dies = seed in die_seeds
        self._calls = 0

    def step(self, action):
        self._calls += 1
        if self._dies and self._calls == 4:
            import os  # pylint: disable=import-outside-toplevel
            os._exit(1)  # pylint: disable=protected-access
        return super().step(action)


class ReplayablePointReach(PointReach):
    """A PointReach that saves what its next reset draws from (`episode_start_state`), as the tasks'
    environments do, so that a rollout saved mid-episode replays that episode on restore."""

    def episode_start_state(self):
        return {'rng': np.array(json.dumps(self._rng.bit_generator.state))}

    def set_episode_start_state(self, arrays):
        self._rng.bit_generator.state = json.loads(str(arrays['rng']))

    def step(self, action):
        # Replayed actions come back as float64; the dynamics see the float32 the policy took.
        return super().step(np.asarray(action, np.float32))
