"""Evaluations split into shards, in this process or as Ray tasks, give the serial run's result."""

import dataclasses
import pytest

from cnrl_suite import evaluation
from cnrl_suite import hierarchy
from cnrl_suite import library

# The result, without what depends on the machine's speed.
_SPEED = ('steps_per_second', 'wall_seconds')


def _result(measured):
    return {k: v for k, v in measured.to_dict().items() if k not in _SPEED}


def test_shards_are_contiguous_and_cover_every_episode_once():
    assert evaluation.shards(10, 3) == [(0, 4), (4, 3), (7, 3)]
    assert evaluation.shards(2, 5) == [(0, 1), (1, 1)]
    assert evaluation.shards(7, 1) == [(0, 7)]


def test_a_shard_starting_at_episode_k_runs_the_serial_runs_episode_k():
    # Episode 2 at seed 2004 fails (Orient tips the prism): its record carries a cause and its ends.
    network = library.build('multilevel', 'learned')
    serial = evaluation.run_episodes(network, seed=2004, first=0, count=4)
    shard = evaluation.run_episodes(network, seed=2004, first=1, count=3)
    assert [dataclasses.asdict(r) for r in shard] == [dataclasses.asdict(r) for r in serial[1:]]
    assert [r.index for r in shard] == [1, 2, 3]
    assert shard[1].cause == 'orient: prism_tipped' and not shard[1].success
    assert hierarchy.loop_at_episode(network, 2004, 2).run_episode().env_steps == shard[1].env_steps
    # Records merge in episode order, whichever worker returned them first.
    split = serial[:1] + shard
    merged = evaluation.summarize(list(reversed(split)), seed=2004, wall_seconds=1.0)
    whole = evaluation.summarize(serial, seed=2004, wall_seconds=2.0)
    assert _result(merged) == _result(whole) and whole.failed_episodes[0]['episode'] == 2
    with pytest.raises(ValueError, match='not episodes 0, 1, ...'):
        evaluation.summarize(split[1:], seed=2004, wall_seconds=1.0)


@pytest.mark.ray
@pytest.mark.xdist_group('ray')
def test_ray_evaluation_gives_the_serial_result_for_any_number_of_workers(ray_local):
    network = library.build('multilevel', 'learned', invalid_child='noop')
    serial = _result(evaluation.evaluate_network(network, episodes=12, seed=2000))
    for workers in (2, 5):
        sharded = evaluation.evaluate_network(network, episodes=12, seed=2000, workers=workers, backend='ray')
        assert _result(sharded) == serial, workers
    with pytest.raises(ValueError, match="`backend` must be one of \\('local', 'ray'\\), got 'spark'"):
        evaluation.evaluate_network(network, episodes=2, seed=0, backend='spark')
