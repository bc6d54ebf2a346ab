"""Tests for agents.observations and agents.running_stats."""

import collections

import numpy as np
import pytest
from dm_env import specs

from agents import observations
from agents import running_stats


def test_flatten_follows_spec_order_not_dict_order():
    spec = collections.OrderedDict(
        [('b', specs.Array((2,), np.float64)), ('a', specs.Array((), np.float64)),
         ('legal_actions', specs.Array((3,), np.float32))])
    keys = observations.observation_keys(spec, exclude=('legal_actions',))
    assert keys == ('b', 'a')
    assert observations.observation_size(spec) == 6
    assert observations.observation_size(spec, exclude=('legal_actions',)) == 3
    obs = {'a': 5.0, 'legal_actions': np.ones(3), 'b': np.array([1.0, 2.0])}
    flat = observations.flatten_observation(obs, keys)
    np.testing.assert_array_equal(flat, [1.0, 2.0, 5.0])
    assert flat.dtype == np.float32


def test_flatten_array_and_missing_key():
    np.testing.assert_array_equal(
        observations.flatten_observation(np.array([[1, 2], [3, 4]])), [1, 2, 3, 4])
    assert observations.observation_size(specs.Array((2, 3), np.float32)) == 6
    with pytest.raises(ValueError, match="lacks key 'c'"):
        observations.flatten_observation({'a': 1.0}, ('a', 'c'))
    with pytest.raises(ValueError, match='no features'):
        observations.observation_keys({'legal_actions': None}, exclude=('legal_actions',))


def test_running_stats_match_numpy_and_merge_equals_pooled():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(300, 4))
    whole = running_stats.RunningMeanStd(4)
    whole.update(data[:100])
    whole.update(data[100:])
    np.testing.assert_allclose(whole.mean, data.mean(0), rtol=1e-12)
    np.testing.assert_allclose(whole.variance, data.var(0), rtol=1e-10)

    workers = [running_stats.RunningMeanStd(4) for _ in range(3)]
    for worker, chunk in zip(workers, np.split(data, [50, 220])):
        worker.update(chunk)
    merged = running_stats.RunningMeanStd(4)
    for worker in workers:
        merged.merge(worker)
    assert merged.count == 300
    np.testing.assert_allclose(merged.mean, whole.mean, rtol=1e-12)
    np.testing.assert_allclose(merged.m2, whole.m2, rtol=1e-10)


def test_normalize_clips_and_floors_variance():
    stats = running_stats.RunningMeanStd(2)
    params = stats.params()  # No data: mean 0, variance 1.
    np.testing.assert_array_equal(running_stats.normalize(np.array([0.5, 9.0]), params),
                                  [0.5, 5.0])
    stats.update(np.array([[1.0, 0.0], [1.0, 2.0]]))  # Variances 0 and 1.
    np.testing.assert_allclose(stats.std, [0.1, 1.0])  # Floor 1e-2 on the variance.
    np.testing.assert_allclose(
        running_stats.normalize(np.array([1.2, 3.0]), stats.params()), [2.0, 2.0], rtol=1e-6)


def test_state_round_trip_and_shape_errors():
    stats = running_stats.RunningMeanStd(3)
    stats.update(np.arange(12.0).reshape(4, 3))
    other = running_stats.RunningMeanStd(3)
    other.set_state(stats.state())
    np.testing.assert_array_equal(other.std, stats.std)
    with pytest.raises(ValueError, match=r'rows must have shape \(3,\)'):
        stats.update(np.zeros((2, 4)))
    with pytest.raises(ValueError, match='min_variance'):
        running_stats.RunningMeanStd(3, min_variance=0.0)
