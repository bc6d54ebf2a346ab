"""Random streams derived from a run's seed: children of `np.random.SeedSequence(seed)`, never offsets.

A run hands each of its random consumers its own stream, named: `derive(seed, 'evaluation', k)` is the
seed of the k-th evaluation, `derive(seed, 'environment')` the training environment's. Every stream is
a child of `SeedSequence(seed)` (`spawn_key=(stream, *index)`), so streams of one seed are independent
of each other and of every other seed's; with added offsets (`seed + 10_000 + k`) one seed's
evaluation stream could be another seed's training stream in a sweep.
"""

import numpy as np

from tasks.shared import configs

# The named streams, in the order of their spawn keys (append new ones: the order fixes the seeds).
STREAMS = ('environment', 'agent', 'evaluation', 'recording', 'stage')


def sequence(seed: int, stream: str, *index: int) -> np.random.SeedSequence:
    """The SeedSequence of `stream` (and `index`, e.g. the evaluation's count) under the run's `seed`."""
    if stream not in STREAMS:
        raise ValueError(f'unknown random stream {stream!r}; the streams are {", ".join(STREAMS)}')
    seed = configs.check_seed(seed)
    return np.random.SeedSequence(seed, spawn_key=(STREAMS.index(stream), *map(int, index)))


def derive(seed: int, stream: str, *index: int) -> int:
    """`sequence(...)` as one 32-bit integer seed, for `tasks.load(seed=...)` and the agents."""
    return int(sequence(seed, stream, *index).generate_state(1)[0])
