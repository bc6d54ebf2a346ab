"""Replaying the starts a learner failed from: a training curriculum over a task's own starts.

Greedy Lift policies levelled off at 90-95%, the same few starts (the finger line 8-10 degrees off the
prism's axis) failing whatever the seed: about 1 in 10 starts, a few per 1,024-step batch. Replaying
them took 6 seeds of 8 to 95% by 1 M samples, where 1 of 5 got there without (docs/experiments.md, "What
Lift needed", item 10). Like prioritized level replay (Jiang et al., 2021), a task given a
`FailedStartReplay` remembers the full physics state of each start whose episode did not succeed
(time limit included) and begins `share` of its resets from one of them, drawn at random and taken out
of the buffer; it goes back in if it fails again. Only training environments get one: evaluations
draw the task's own starts.
"""

import collections
from typing import Callable, Optional

import numpy as np

from tasks.shared import concept
from tasks.shared import recorded_starts


class FailedStartReplay:
    """A bounded buffer of failed starts and the share of resets that replay one."""

    def __init__(self, share: float, capacity: int = 256):
        if not 0.0 < share < 1.0:
            raise ValueError(f'the share of resets replaying a failed start must be in (0, 1), got {share!r}')
        if capacity < 1:
            raise ValueError(f'the failed-start buffer needs a capacity of at least 1, got {capacity!r}')
        self.share = share
        self._buffer = collections.deque(maxlen=capacity)  # The oldest failures go first when full.
        self._current = None  # The physics state the running episode started from.
        self.replays = 0

    def __len__(self):
        return len(self._buffer)

    def start(self, physics, random_state, previous_outcome: Optional[concept.Outcome],
              draw_start: Callable[[], None]) -> bool:
        """Starts an episode: files the last episode's start if it failed, then replays a failed start
        for `share` of the resets (while any are stored) or calls `draw_start`. Returns whether it
        replayed."""
        if self._current is not None and previous_outcome not in (None, concept.Outcome.SUCCESS):
            self._buffer.append(self._current)
        replay = bool(self._buffer) and random_state.uniform() < self.share
        if replay:
            index = random_state.randint(len(self._buffer))
            recorded_starts.restore_state(physics, self._buffer[index])
            del self._buffer[index]
            self.replays += 1
        else:
            draw_start()
        self._current = recorded_starts.physics_state(physics)
        return replay

    def state(self) -> dict:
        """The buffer, the running episode's start and the replay count, as named arrays (for a
        training checkpoint that resumes exactly)."""
        stored = list(self._buffer) + ([self._current] if self._current is not None else [])
        arrays = {f'buffer_{name}': value for name, value in recorded_starts.stack_states(stored).items()}
        arrays['has_current'] = np.array(self._current is not None)
        arrays['replays'] = np.array(self.replays)
        return arrays

    def set_state(self, arrays) -> None:
        """Restores what `state` returned."""
        rows = recorded_starts.unstack_states(
            {k[len('buffer_'):]: v for k, v in arrays.items() if k.startswith('buffer_')})
        self._current = rows.pop() if bool(arrays['has_current']) else None
        self._buffer.clear()
        self._buffer.extend(rows)
        self.replays = int(arrays['replays'])
