"""One place that turns dm_env observations into flat float vectors.

Observations are either one array or a mapping of arrays (dm_control gives an
`OrderedDict`). A mapping is flattened in the order of its *spec's* keys, so the
same feature always lands in the same input unit whatever order a dict was built in.
"""

from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

LEGAL_ACTIONS_KEY = 'legal_actions'  # Observation key carrying a {0,1} action mask.


def observation_keys(spec: Any, exclude: Sequence[str] = ()) -> Optional[Tuple[str, ...]]:
    """Keys of a dict spec in spec order minus `exclude`; None for an array spec."""
    if isinstance(spec, Mapping):
        keys = tuple(k for k in spec.keys() if k not in exclude)
        if not keys:
            raise ValueError(f'`spec` has no features besides {tuple(exclude)!r}: {spec!r}')
        return keys
    return None


def observation_size(spec: Any, exclude: Sequence[str] = ()) -> int:
    """Length of the flat vector `flatten_observation` makes for `spec`."""
    keys = observation_keys(spec, exclude)
    if keys is None:
        return int(np.prod(spec.shape, dtype=np.int64))
    return int(sum(np.prod(spec[k].shape, dtype=np.int64) for k in keys))


def flatten_observation(observation: Any,
                        keys: Optional[Sequence[str]] = None) -> np.ndarray:
    """Concatenates an observation into a float32 vector.

    Args:
      observation: an array, or a mapping of arrays.
      keys: for a mapping, the keys to use in order (from `observation_keys(spec)`);
        None uses the mapping's own order.

    Returns:
      A 1-D float32 array.
    """
    if isinstance(observation, Mapping):
        if keys is None:
            keys = tuple(observation.keys())
        missing = [key for key in keys if key not in observation]
        if missing:
            raise ValueError(f'observation lacks key {missing[0]!r}; it has {tuple(observation)!r}')
        # One call that flattens, casts and joins (a third of the time of a cast per part, every step).
        return np.concatenate([observation[key] for key in keys], axis=None, dtype=np.float32,
                              casting='unsafe')
    return np.asarray(observation, dtype=np.float32).ravel()
