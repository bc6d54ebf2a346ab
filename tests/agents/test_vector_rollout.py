"""Workers that step several environments in lockstep with one policy forward pass a step."""

import functools

import jax
import numpy as np
import pytest

from agents import checkpointing
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from agents.trpo import networks
from agents.trpo import vector_rollout
from agents.trpo import workers as workers_lib
import toy_envs

_FACTORY = functools.partial(toy_envs.ReplayablePointReach, time_limit=7)
_PER_STEP = ('observations', 'actions', 'rewards', 'discounts', 'next_observations', 'ends', 'truncations',
             'terminations', 'steps')


def _policy_params(seed=0):
    nets = networks.make_networks(2, 1, (8,))
    return jax.device_get(networks.init_params(nets, jax.random.PRNGKey(seed))[0])


def _assert_batches_equal(a, b):
    for name in workers_lib.Batch._fields:
        if not name.endswith('_seconds'):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), name)


def test_lockstep_environments_keep_the_seeds_episodes_and_noise_of_their_own_workers():
    params = _policy_params()
    with workers_lib.InProcessWorkers(_FACTORY, seed=3, num_envs=1, envs_per_worker=3) as lockstep, \
            workers_lib.InProcessWorkers(_FACTORY, seed=3, num_envs=3) as separate:
        assert lockstep.num_workers == 3 and lockstep.num_processes == 1
        for _ in range(3):
            a, b = lockstep.collect(params, None, 14), separate.collect(params, None, 14)
            # Shares 5 + 5 + 4 in environment order, the episodes ending where the separate workers' do.
            for name in ('ends', 'truncations', 'terminations', 'steps', 'discounts', 'episode_lengths'):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name), name)
            assert a.ends[4] and a.ends[9] and a.ends[13]
            # The same starts and noise; the means of one forward pass over 3 states may differ from
            # one state's in the last bit of float32.
            for name in ('observations', 'actions', 'rewards', 'next_observations', 'episode_returns'):
                np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-5, atol=1e-6,
                                           err_msg=name)
        assert a.environment_seconds > 0 and a.actor_seconds > 0


def test_processes_with_lockstep_environments_give_the_in_process_batches():
    params = _policy_params()
    with workers_lib.LocalProcessWorkers(_FACTORY, seed=3, num_workers=2, envs_per_worker=2) as local, \
            workers_lib.InProcessWorkers(_FACTORY, seed=3, num_envs=2, envs_per_worker=2) as inproc:
        assert (local.num_workers, local.num_processes) == (4, 2)
        for _ in range(2):
            _assert_batches_equal(local.collect(params, None, 13), inproc.collect(params, None, 13))
        assert len(local.state()) == 4


def test_lockstep_workers_resume_every_environment_exactly():
    params = _policy_params()
    with workers_lib.InProcessWorkers(_FACTORY, seed=1, num_envs=2, envs_per_worker=2) as first:
        first.collect(params, None, 10)  # Each environment is 3 or 2 steps into its first episode.
        saved = first.state()
        expected = first.collect(params, None, 11)
    with workers_lib.InProcessWorkers(_FACTORY, seed=1, num_envs=2, envs_per_worker=2) as resumed:
        resumed.restore(saved)
        _assert_batches_equal(resumed.collect(params, None, 11), expected)
        with pytest.raises(ValueError, match='3 saved rollouts for 4 workers'):
            resumed.restore(saved[:3])
    with pytest.raises(ValueError, match='2 saved rollouts for a worker of 3 environments'):
        vector_rollout.VectorRollout(_FACTORY, 0, range(3)).restore(saved[:2])


def test_the_agent_trains_on_lockstep_workers_and_resumes_only_with_as_many_per_worker(tmp_path):
    config = trpo_config.TRPOConfig(timesteps_per_batch=64, value_minibatch_size=16, num_workers=0,
                                    envs_per_worker=4)
    path = str(tmp_path / 'trpo.npz')
    with trpo_agent.TRPO(_FACTORY, config, seed=2) as agent:
        assert agent.workers.num_workers == 4
        metrics = agent.update()
        assert metrics['num_steps'] == 64 and metrics['mean_kl'] <= 1.5 * config.max_kl
        agent.save(path)
        expected = agent.update()['episode_returns']
    with trpo_agent.TRPO(_FACTORY, config, seed=2) as resumed:
        resumed.restore(path, workers=True)
        assert resumed.update()['episode_returns'] == expected
    other = trpo_config.TRPOConfig(timesteps_per_batch=64, value_minibatch_size=16, num_workers=0,
                                   envs_per_worker=2)
    with trpo_agent.TRPO(_FACTORY, other, seed=2) as agent:
        with pytest.raises(checkpointing.CheckpointError, match='stepped 4 environments per worker'):
            agent.restore(path, workers=True)


def test_lockstep_environments_are_refused_where_they_cannot_run():
    with pytest.raises(ValueError, match='envs_per_worker'):
        trpo_config.TRPOConfig(envs_per_worker=0)
    with pytest.raises(ValueError, match='needs the local backend'):
        trpo_agent.make_workers(_FACTORY, 0, 2, backend='ray', envs_per_worker=2)
    with pytest.raises(ValueError, match='at least one environment'):
        vector_rollout.VectorRollout(_FACTORY, 0, [])
