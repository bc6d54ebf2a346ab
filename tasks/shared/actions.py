"""Checks that an action fits its spec before it reaches the physics."""

import numpy as np
from dm_env import specs

_BOUND_TOLERANCE = 1e-6  # Float round-off allowed past a bound, in the action's units.


class ActionCheck:
    """Checks actions against one spec: called with an action, returns it as a float array, raising
    ValueError if its shape, values or range are wrong. The bounds and their tolerance are worked out
    once, since a task checks every step's action.

    Actions are never clipped here: an out-of-range command is the caller's bug (clip with
    `np.clip(action, spec.minimum, spec.maximum)` if that is what you mean), and MuJoCo's own ctrlrange
    clamp would hide it.
    """

    def __init__(self, spec: specs.BoundedArray):
        self._spec = spec
        self._low = spec.minimum - _BOUND_TOLERANCE
        self._high = spec.maximum + _BOUND_TOLERANCE

    def __call__(self, action) -> np.ndarray:
        spec = self._spec
        action = np.asarray(action)
        if action.dtype.kind not in 'fiu':  # Complex, bool, str or object: float64 would drop or fail.
            raise ValueError(f'action must hold real numbers, got dtype {action.dtype} ({spec.name})')
        action = action.astype(np.float64, copy=False)
        if action.shape != spec.shape:
            raise ValueError(f'action has shape {action.shape}, expected {spec.shape} ({spec.name})')
        # One pass for the common case: NaN fails both comparisons, so it lands in the checks below.
        if ((action >= self._low) & (action <= self._high)).all():
            return action
        if not np.all(np.isfinite(action)):
            raise ValueError(f'action contains NaN or infinite values: {action}')
        bad = np.flatnonzero((action < self._low) | (action > self._high))
        raise ValueError(f'action entries {bad.tolist()} are outside the spec bounds '
                         f'[{spec.minimum[bad]}, {spec.maximum[bad]}]: {action[bad]}')
