"""Running mean/variance of observations, for input normalization (numpy).

Statistics are kept as (count, mean, M2) and combined with Chan et al.'s parallel
update, so per-worker statistics merge into exactly the statistics of the pooled data:
"Updating Formulae and a Pairwise Algorithm for Computing Sample Variances" (1979).

Normalization follows OpenAI Baselines' policies: ``clip((x - mean) / std, -5, 5)``
with the variance floored (Baselines floors it at 1e-2). Before any data the mean is
0 and the variance 1, so an untrained agent sees its raw (clipped) observations.
"""

from typing import Mapping, NamedTuple

import numpy as np

_MIN_VARIANCE = 1e-2  # Baselines' `RunningMeanStd` floor on the variance.
_CLIP = 5.0  # Baselines clips normalized observations to [-5, 5].


class NormalizerParams(NamedTuple):
    """What an actor needs to normalize: frozen mean and std (float32)."""
    mean: np.ndarray
    std: np.ndarray


def normalize(x: np.ndarray, params: NormalizerParams, clip: float = _CLIP) -> np.ndarray:
    """Standardizes `x` (any leading batch shape) and clips to [-clip, clip]."""
    return np.clip((x - params.mean) / params.std, -clip, clip).astype(np.float32)


class RunningMeanStd:
    """Mergeable running mean and variance of vectors of shape `shape`."""

    def __init__(self, shape, min_variance: float = _MIN_VARIANCE):
        if min_variance <= 0:
            raise ValueError(f'`min_variance` must be positive, got {min_variance!r}')
        self.shape = tuple(np.atleast_1d(shape)) if np.ndim(shape) else (int(shape),)
        self.min_variance = float(min_variance)
        self.count = 0.0
        self.mean = np.zeros(self.shape, np.float64)
        self.m2 = np.zeros(self.shape, np.float64)  # Sum of squared deviations.

    @property
    def variance(self) -> np.ndarray:
        if self.count == 0:
            return np.ones(self.shape, np.float64)
        return self.m2 / self.count

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.variance, self.min_variance))

    def update(self, batch: np.ndarray) -> None:
        """Adds the rows of `batch` (shape (n,) + shape)."""
        batch = np.asarray(batch, np.float64)
        if batch.shape[1:] != self.shape:
            raise ValueError(f'`batch` rows must have shape {self.shape}, got {batch.shape[1:]}')
        if batch.shape[0] == 0:
            return
        mean = batch.mean(axis=0)
        m2 = ((batch - mean) ** 2).sum(axis=0)
        self._combine(float(batch.shape[0]), mean, m2)

    def merge(self, other: 'RunningMeanStd') -> None:
        """Adds the data summarized by `other` (e.g. another worker's statistics)."""
        if other.shape != self.shape:
            raise ValueError(f'`other` has shape {other.shape}, expected {self.shape}')
        if other.count:
            self._combine(other.count, other.mean, other.m2)

    def _combine(self, count: float, mean: np.ndarray, m2: np.ndarray) -> None:
        total = self.count + count
        delta = mean - self.mean
        self.mean = self.mean + delta * (count / total)
        self.m2 = self.m2 + m2 + delta ** 2 * (self.count * count / total)
        self.count = total

    def params(self) -> NormalizerParams:
        """A frozen float32 snapshot for actors and the learner."""
        return NormalizerParams(self.mean.astype(np.float32), self.std.astype(np.float32))

    def state(self) -> Mapping[str, np.ndarray]:
        """Arrays to checkpoint; `from_state` inverts it."""
        return {'count': np.asarray(self.count, np.float64), 'mean': self.mean.copy(),
                'm2': self.m2.copy()}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        mean = np.asarray(state['mean'], np.float64)
        if mean.shape != self.shape:
            raise ValueError(f'state mean has shape {mean.shape}, expected {self.shape}')
        self.count = float(state['count'])
        self.mean = mean.copy()
        self.m2 = np.asarray(state['m2'], np.float64).copy()
