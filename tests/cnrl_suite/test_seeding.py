"""Derived random streams are SeedSequence children of the run's seed, distinct across streams and seeds."""

import numpy as np
import pytest

from cnrl_suite import seeding


def test_a_stream_is_a_spawned_child_of_the_run_seed():
    children = np.random.SeedSequence(7).spawn(len(seeding.STREAMS))
    evaluation = seeding.STREAMS.index('evaluation')
    assert seeding.derive(7, 'evaluation') == int(children[evaluation].generate_state(1)[0])
    # An index goes one level down: the k-th evaluation is the k-th child of the evaluation stream.
    assert seeding.derive(7, 'evaluation', 3) == int(children[evaluation].spawn(4)[3].generate_state(1)[0])


def test_no_seed_in_a_sweep_draws_another_seeds_stream():
    # What `seed + 10_000 + k` allowed: seed 0's evaluation at k = 5 was seed 5's at k = 0.
    derived = [seeding.derive(seed, stream, *index) for seed in range(10)
               for stream, index in [('environment', ()), ('agent', ())]
               + [('evaluation', (k,)) for k in range(0, 500, 50)]]
    assert len(set(derived)) == len(derived)


def test_streams_and_seeds_are_checked():
    with pytest.raises(ValueError, match="unknown random stream 'training'; the streams are environment"):
        seeding.derive(0, 'training')
    with pytest.raises(ValueError, match=r'`seed` must be in \[0, 2\*\*32\), got -1'):
        seeding.derive(-1, 'agent')
