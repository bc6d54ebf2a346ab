"""Ray rollout workers: the batches and checkpoints of local processes, and workers that die replaced."""

import functools
import json

import jax
import numpy as np
import pytest

from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from agents.trpo import workers as workers_lib
import toy_envs

pytestmark = [pytest.mark.ray, pytest.mark.xdist_group('ray')]

_FACTORY = functools.partial(toy_envs.PointReach, time_limit=7)
_CONFIG = trpo_config.TRPOConfig(timesteps_per_batch=64, value_minibatch_size=16)


def _assert_batches_equal(a, b):
    for name in workers_lib.Batch._fields:
        if not name.endswith('_seconds'):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), name)


def _checkpoint_arrays(path):
    """A checkpoint's arrays, its header's JSON without the timings (they differ from run to run)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != '__header__'}
        header = json.loads(bytes(data['__header__']).decode())
    del header['extra']['timing']
    arrays['__header__'] = np.frombuffer(json.dumps(header, sort_keys=True).encode(), np.uint8)
    return arrays


def test_ray_batches_and_checkpoints_are_those_of_local_processes(ray_local, tmp_path):
    paths = {}
    batches = {}
    for backend in ('local', 'ray'):
        with trpo_agent.TRPO(_FACTORY, _CONFIG, seed=4, num_workers=2, backend=backend) as agent:
            assert type(agent.workers).__name__ == ('RayWorkers' if backend == 'ray' else 'LocalProcessWorkers')
            for _ in range(3):
                metrics = agent.update()
            assert metrics['restarted_workers'] == []
            batches[backend] = agent.workers.collect(agent.get_variables(['policy'])[0],
                                                     agent.normalizer.params(), 13)
            paths[backend] = str(tmp_path / f'{backend}.npz')
            agent.save(paths[backend])
    _assert_batches_equal(batches['local'], batches['ray'])
    local, ray = _checkpoint_arrays(paths['local']), _checkpoint_arrays(paths['ray'])
    assert local.keys() == ray.keys() and any(k.startswith('workers/1/') for k in local)
    for name in local:
        np.testing.assert_array_equal(local[name], ray[name], name)


def test_a_run_saved_on_local_processes_resumes_on_ray_exactly(ray_local, tmp_path):
    # A real task: its workers save their running episodes, and the Ray actors replay them.
    from cnrl_suite.training import concept as concept_training  # pylint: disable=import-outside-toplevel
    factory = functools.partial(concept_training.training_environment, 'orient', {}, 0.0)
    config = trpo_config.TRPOConfig(timesteps_per_batch=96, value_minibatch_size=32)
    path = str(tmp_path / 'trpo.npz')
    with trpo_agent.TRPO(factory, config, seed=1, num_workers=2, backend='local') as agent:
        agent.update()
        agent.save(path)
        expected = agent.update()
        expected_batch = agent.workers.collect(agent.get_variables(['policy'])[0], agent.normalizer.params(), 20)
    with trpo_agent.TRPO.from_checkpoint(path, factory, seed=1, num_workers=2, workers=True,
                                         backend='ray') as resumed:
        got = resumed.update()
        got_batch = resumed.workers.collect(resumed.get_variables(['policy'])[0], resumed.normalizer.params(), 20)
    assert got['num_steps'] == expected['num_steps'] == 192
    assert got['episode_returns'] == expected['episode_returns']
    _assert_batches_equal(got_batch, expected_batch)


def test_a_killed_worker_is_replaced_with_new_seeds_and_the_batch_says_so(ray_local):
    params = jax.device_get(trpo_agent.TRPO(_FACTORY, _CONFIG, num_workers=0).get_variables(['policy'])[0])
    from agents.trpo import ray_workers  # pylint: disable=import-outside-toplevel
    workers = ray_workers.RayWorkers(_FACTORY, seed=3, num_workers=2)
    reference = workers_lib.InProcessWorkers(_FACTORY, seed=3, num_envs=2)
    try:
        _assert_batches_equal(workers.collect(params, None, 14), reference.collect(params, None, 14))
        ray_local.kill(workers._actors[1], no_restart=True)  # The machine under worker 1 goes away.
        batch = workers.collect(params, None, 14)
        assert batch.restarted_workers.tolist() == [1] and workers.restarts == [0, 1]
        assert len(batch.rewards) == 14 and batch.ends[6] and batch.ends[13]
        expected = reference.collect(params, None, 14)
        # Worker 0 goes on as before; worker 1 starts a new episode from its next generation's seeds.
        _assert_batches_equal(_segment(batch, 0, 7), _segment(expected, 0, 7))
        fresh = workers_lib.Rollout(_FACTORY, 3, 1, generation=1)
        np.testing.assert_array_equal(batch.observations[7:], fresh.collect(params, None, 7).observations)
        assert batch.steps[7] == 0
        assert workers.collect(params, None, 14).restarted_workers.tolist() == []  # The run goes on.
    finally:
        workers.close()
        reference.close()


def _segment(batch, start, stop):
    return batch._replace(**{name: getattr(batch, name)[start:stop] for name in
                             ('observations', 'actions', 'rewards', 'discounts', 'next_observations', 'ends',
                              'truncations', 'terminations', 'steps')},
                          episode_returns=batch.episode_returns[:0], episode_lengths=batch.episode_lengths[:0],
                          restarted_workers=batch.restarted_workers[:0])


def test_a_worker_that_dies_mid_batch_is_replaced_and_one_that_keeps_dying_stops_the_run(ray_local):
    from agents.trpo import ray_workers  # pylint: disable=import-outside-toplevel
    params = jax.device_get(trpo_agent.TRPO(_FACTORY, _CONFIG, num_workers=0).get_variables(['policy'])[0])
    first_seed = workers_lib.worker_seeds(5, 0)[0]
    factory = functools.partial(toy_envs.DyingPointReach, die_seeds=(first_seed,))
    with ray_workers.RayWorkers(factory, seed=5, num_workers=2) as workers:
        batch = workers.collect(params, None, 10)
        assert batch.restarted_workers.tolist() == [0] and len(batch.rewards) == 10
        assert workers.restarts == [1, 0]
    every_seed = [workers_lib.worker_seeds(5, 0, generation)[0] for generation in range(2)]
    factory = functools.partial(toy_envs.DyingPointReach, die_seeds=tuple(every_seed))
    with pytest.raises(RuntimeError, match='rollout worker 0 died 2 times, more than max_restarts=1'):
        with ray_workers.RayWorkers(factory, seed=5, num_workers=1, max_restarts=1) as workers:
            workers.collect(params, None, 10)


def test_a_rollout_that_raises_is_reported_not_restarted(ray_local):
    from agents.trpo import ray_workers  # pylint: disable=import-outside-toplevel
    params = jax.device_get(trpo_agent.TRPO(_FACTORY, _CONFIG, num_workers=0).get_variables(['policy'])[0])
    del params['mean']
    with ray_workers.RayWorkers(_FACTORY, seed=0, num_workers=1) as workers:
        with pytest.raises(RuntimeError, match="(?s)rollout worker 0 failed.*lack module 'mean'"):
            workers.collect(params, None, 4)
        assert workers.restarts == [0]
