"""Uniform replay: a numpy ring buffer of transitions (Baselines `ReplayBuffer`)."""

from typing import Dict, NamedTuple

import numpy as np


class Transitions(NamedTuple):
    """A batch of transitions (leading axis B); also the learner's input."""
    features_tm1: np.ndarray  # (B, features) float32, state acted in.
    a_tm1: np.ndarray  # (B,) int32, action taken.
    r_t: np.ndarray  # (B,) float32, reward.
    discount_t: np.ndarray  # (B,) float32, target discount (see DQNConfig).
    features_t: np.ndarray  # (B, features) float32, next state.
    legal_t: np.ndarray  # (B, num_actions) float32, legal actions at the next state.


class ReplayBuffer:
    """Fixed-capacity ring buffer; the oldest transition is overwritten first."""

    def __init__(self, capacity: int, feature_size: int, num_actions: int):
        if capacity <= 0:
            raise ValueError(f'`capacity` must be positive, got {capacity!r}')
        self.capacity = capacity
        self._storage = Transitions(
            features_tm1=np.zeros((capacity, feature_size), np.float32),
            a_tm1=np.zeros(capacity, np.int32),
            r_t=np.zeros(capacity, np.float32),
            discount_t=np.zeros(capacity, np.float32),
            features_t=np.zeros((capacity, feature_size), np.float32),
            legal_t=np.zeros((capacity, num_actions), np.float32))
        self._next = 0  # Index the next transition is written to.
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, features_tm1, a_tm1, r_t, discount_t, features_t, legal_t) -> None:
        i = self._next
        for array, value in zip(self._storage,
                                (features_tm1, a_tm1, r_t, discount_t, features_t, legal_t)):
            array[i] = value
        self._next = (i + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Transitions:
        """`batch_size` transitions drawn uniformly with replacement (as Baselines)."""
        if self._size == 0:
            raise ValueError('cannot sample from an empty replay buffer')
        idx = rng.integers(0, self._size, size=batch_size)
        return Transitions(*(array[idx] for array in self._storage))

    def state(self) -> Dict[str, np.ndarray]:
        """Arrays for checkpoints (only the filled part)."""
        state = {name: array[:self._size].copy()
                 for name, array in zip(Transitions._fields, self._storage)}
        state['next'] = np.asarray(self._next, np.int64)
        return state

    def set_state(self, state: Dict[str, np.ndarray]) -> None:
        size = len(state['a_tm1'])
        if size > self.capacity:
            raise ValueError(f'state holds {size} transitions, capacity is {self.capacity}')
        for name, array in zip(Transitions._fields, self._storage):
            value = np.asarray(state[name])
            if value.shape[1:] != array.shape[1:] or len(value) != size:
                raise ValueError(f'replay field {name!r} has shape {value.shape}, expected '
                                 f'({size},) + {array.shape[1:]}')
            array[:size] = value
        self._size = size
        self._next = int(state['next'])
