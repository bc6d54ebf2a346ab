"""The throughput model of rollout workers, the stand-in workers it is simulated with, and the benchmark."""

from concurrent import futures
import json

import numpy as np
import pytest

from agents.trpo import workers as workers_lib
from cnrl_suite import worker_scaling


def _recorded(steps=10):
    per_step = lambda dtype, shape=(): np.arange(steps, dtype=dtype).reshape((steps,) + shape)
    return workers_lib.Batch(
        observations=per_step(np.float32, ()).reshape(steps, 1), actions=np.zeros((steps, 1), np.float32),
        rewards=per_step(np.float32), discounts=np.ones(steps, np.float32),
        next_observations=per_step(np.float32).reshape(steps, 1) + 1, ends=np.zeros(steps, bool),
        truncations=np.zeros(steps, bool), terminations=np.zeros(steps, bool), steps=per_step(np.int64),
        episode_returns=np.array([1.0]), episode_lengths=np.array([3]), restarted_workers=np.zeros(0, np.int64),
        environment_seconds=1.0, actor_seconds=1.0)


def test_stand_in_workers_return_the_recorded_steps_in_turn_each_segment_ended():
    workers = worker_scaling.StandInWorkers(_recorded(), num_workers=3, step_seconds=1e-4, call_seconds=1e-4)
    first = workers.collect({'w': np.zeros(2)}, None, 7)
    np.testing.assert_array_equal(first.rewards, [0, 1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(np.flatnonzero(first.ends), [2, 4, 6])  # Shares 3, 2, 2.
    assert len(first.episode_returns) == 0 and first.environment_seconds >= 7e-4
    second = workers.collect({'w': np.zeros(2)}, None, 6)  # Goes on, wrapping around the recording.
    np.testing.assert_array_equal(second.rewards, [7, 8, 9, 0, 1, 2])
    workers.close()


def test_the_model_finds_the_peak_and_where_the_learner_takes_half():
    parts = dict(step_seconds=0.001, ray_call_seconds=0.004, learner_seconds={1024: 0.012})
    # B / W * step + W * call is least at W = sqrt(B * step / call) = 16.
    assert worker_scaling.model_samples_per_second(parts, 16, 1024) == pytest.approx(1024 / (0.064 + 0.064 + 0.012))
    limits = worker_scaling.model_limits(parts, 1024)
    assert limits['peak_workers'] == 16 and limits['learner_under_half_always']
    assert limits['learner_under_half_up_to_free_calls'] == 85  # 1024 * 0.001 / 0.012 = 85.3.
    cheap = worker_scaling.model_limits(dict(parts, ray_call_seconds=1e-6), 1024)
    assert cheap['learner_under_half_up_to'] == 85 and not cheap['learner_under_half_always']
    assert cheap['peak_workers'] == 1012  # sqrt(1024 * 0.001 / 1e-6).


@pytest.mark.ray
@pytest.mark.xdist_group('ray')
def test_the_worker_benchmark_runs_end_to_end(ray_local, capsys):
    from launch import bench_workers  # pylint: disable=import-outside-toplevel
    figures = bench_workers.main(['--concept', 'orient', '--workers', '1', '--batch', '256', '--updates', '1',
                                  '--rounds', '1', '--simulate', '1,2', '--batches', '256'])
    printed = capsys.readouterr().out
    assert 'ray / local:' in printed and '| 256 | 2 |' in printed and 'throughput peaks at' in printed
    assert 'local TRPO / random:' in printed
    backends = figures['backends']
    assert backends['ray_to_local'] > 0 and len(figures['simulation']) == 2
    assert len(backends['random_action_rates']) == 1 and backends['random_action_rate'] > 0
    assert backends['local_to_random'] == pytest.approx(
        backends['median']['local']['samples_per_second'] / backends['random_action_rate'])
    assert set(figures['parts']['learner_seconds']) == {256}


def test_the_random_action_rate_is_the_total_over_the_slowest_worker(monkeypatch):
    calls = []

    def seconds(concept, steps, seed):
        calls.append((concept, steps, seed))
        return 2.0 + 2.0 * seed  # Worker 0 takes 2 s, worker 1 takes 4 s.

    monkeypatch.setattr(worker_scaling, '_random_steps_seconds', seconds)
    with futures.ThreadPoolExecutor(2) as pool:
        rate = worker_scaling.random_action_rate(pool, 'orient', 2, 100)
    assert rate == 50.0  # 200 steps over the slower worker's 4 s.
    assert sorted(calls) == [('orient', 100, 0), ('orient', 100, 1)]


def test_the_lockstep_benchmark_compares_k_environments_per_worker_with_one(tmp_path, capsys):
    from launch import bench_workers  # pylint: disable=import-outside-toplevel
    out = tmp_path / 'lockstep.json'
    figures = bench_workers.main(['--concept', 'orient', '--workers', '1', '--envs-per-worker', '2', '--batch',
                                  '64', '--updates', '1', '--rounds', '1', '--json', str(out)])
    printed = capsys.readouterr().out
    assert '2 per worker / 1 per worker:' in printed and 'ray' not in printed
    lockstep = figures['lockstep']
    assert set(lockstep['samples_per_second']) == {'1', '2'} and set(lockstep['per_step']) == {'1', '2'}
    assert lockstep['lockstep_to_single'] == pytest.approx(
        lockstep['samples_per_second']['2'] / lockstep['samples_per_second']['1'])
    assert lockstep['to_random']['2'] == pytest.approx(
        lockstep['samples_per_second']['2'] / lockstep['random_action_rate'])
    assert all(lockstep['per_step'][k]['environment_us_per_step'] > 0 for k in ('1', '2'))
    assert json.loads(out.read_text())['lockstep']['envs_per_worker'] == 2
