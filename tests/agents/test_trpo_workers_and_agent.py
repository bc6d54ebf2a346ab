"""Tests for TRPO rollout workers and the TRPO agent (checkpoints, determinism)."""

import functools

import jax
import numpy as np
import pytest

from agents import checkpointing
from agents import environment_loop
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from agents.trpo import networks
from agents.trpo import workers as workers_lib
import toy_envs

_FACTORY = functools.partial(toy_envs.PointReach, time_limit=7)


def _policy_params(seed=0):
    nets = networks.make_networks(2, 1, (8,))
    return jax.device_get(networks.init_params(nets, jax.random.PRNGKey(seed))[0])


def test_rollout_episodes_continue_across_collects_and_flag_ends():
    workers = workers_lib.InProcessWorkers(_FACTORY, seed=0, num_envs=1)
    params = _policy_params()
    first = workers.collect(params, None, 5)
    assert first.episode_lengths.tolist() == []
    np.testing.assert_array_equal(first.ends, [0, 0, 0, 0, 1])  # Segment end only.
    second = workers.collect(params, None, 5)  # Steps 6..10: the episode ends at 7.
    assert second.episode_lengths.tolist() == [7]
    np.testing.assert_array_equal(second.ends, [0, 1, 0, 0, 1])
    np.testing.assert_array_equal(second.truncations, [0, 1, 0, 0, 0])
    assert not second.terminations.any()
    assert second.discounts[1] == 1.0  # Truncation keeps the discount.
    np.testing.assert_array_equal(first.steps, [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(second.steps, [5, 6, 0, 1, 2])  # Counted within episodes.
    # Successor of the truncated step is the final state (time_left 0), not the reset.
    assert second.next_observations[1, 1] == 0.0 and second.observations[2, 1] == 7.0
    np.testing.assert_array_equal(second.next_observations[2:4], second.observations[3:5])
    np.testing.assert_array_equal(first.next_observations[4], second.observations[0])
    assert second.environment_seconds > 0 and second.actor_seconds > 0
    workers.close()


def test_termination_flagged_with_zero_discount():
    workers = workers_lib.InProcessWorkers(
        functools.partial(toy_envs.PointReach, time_limit=1000), seed=0)
    params = _policy_params()
    params['mean']['b'] = np.array([50.0], np.float32)  # Always push right: |x| hits 2.
    batch = workers.collect(params, None, 40)
    assert batch.terminations.sum() >= 1
    index = int(np.flatnonzero(batch.terminations)[0])
    assert batch.discounts[index] == 0.0 and batch.ends[index]
    assert not batch.truncations.any()
    workers.close()


def test_local_processes_match_in_process():
    params = _policy_params()
    local = workers_lib.LocalProcessWorkers(_FACTORY, seed=3, num_workers=2)
    inproc = workers_lib.InProcessWorkers(_FACTORY, seed=3, num_envs=2)
    try:
        for _ in range(2):
            a, b = local.collect(params, None, 13), inproc.collect(params, None, 13)
            for name in workers_lib.Batch._fields:
                if not name.endswith('_seconds'):
                    np.testing.assert_array_equal(getattr(a, name), getattr(b, name), name)
            assert len(a.rewards) == 13 and a.ends[6] and a.ends[12]  # Shares 7 + 6.
        # The two workers run different environments.
        assert not np.array_equal(a.observations[:6], a.observations[7:13])
    finally:
        local.close()
        inproc.close()


def test_worker_errors_are_reported():
    local = workers_lib.LocalProcessWorkers(_FACTORY, seed=0, num_workers=1)
    try:
        bad = _policy_params()
        del bad['mean']
        with pytest.raises(RuntimeError, match="(?s)rollout worker 0 failed.*lack module 'mean'"):
            local.collect(bad, None, 4)
    finally:
        local.close()
    with pytest.raises(ValueError, match='`num_steps` \\(1\\) must be >='):
        workers_lib.split_steps(1, 2)


def _agent(seed=0, **overrides):
    config = dict(timesteps_per_batch=64, value_minibatch_size=16, num_workers=0)
    config.update(overrides)
    return trpo_agent.TRPO(_FACTORY, trpo_config.TRPOConfig(**config), seed=seed)


def _assert_trees_equal(a, b):
    jax.tree.map(np.testing.assert_array_equal, a, b)


def test_agent_is_deterministic_and_reports_metrics():
    a, b = _agent(seed=5), _agent(seed=5)
    for _ in range(2):
        ma, mb = a.update(), b.update()
    _assert_trees_equal(a.get_variables(['policy', 'value']), b.get_variables(['policy', 'value']))
    for key in ('mean_kl', 'surrogate_improvement', 'line_search_steps', 'entropy',
                'value_loss', 'episode_returns', 'learner_seconds', 'environment_seconds',
                'actor_seconds'):
        assert key in ma
    assert ma['mean_kl'] <= 1.5 * a.config.max_kl
    assert ma['num_steps'] == 128 and ma['num_updates'] == 2
    assert a.num_episodes == 128 // 7 and len(ma['episode_returns']) == 128 // 7 - 64 // 7
    assert ma['episode_returns'] == mb['episode_returns']
    assert a.learner.num_traces == 1


def test_time_left_ends_the_value_mdp_at_the_limit():
    from agents.trpo import learning  # pylint: disable=import-outside-toplevel
    ones = np.ones(3, np.float32)
    inputs = learning.LearnerInputs(*[np.zeros((3, 1), np.float32)] * 4, ones, ones, ones)
    timed = trpo_agent.with_time_left(inputs, np.array([0, 5, 6]), time_limit=7)
    np.testing.assert_allclose(timed.value_extras[:, 0], [1, 2 / 7, 1 / 7], rtol=1e-6)
    np.testing.assert_allclose(timed.next_value_extras[:, 0], [6 / 7, 1 / 7, 0], rtol=1e-6)
    np.testing.assert_array_equal(timed.discounts, [1, 1, 0])  # No bootstrap past the limit.


def test_value_that_sees_the_time_left_predicts_a_countdown():
    # Reward 1 a step for 10 steps, observations pure noise: the return to come is a function of the
    # time alone, so only the value told the time left explains it.
    factory = functools.partial(toy_envs.Countdown, time_limit=10)
    explained = {}
    for time_limit in (0, 10):
        config = trpo_config.TRPOConfig(timesteps_per_batch=200, value_minibatch_size=20, num_workers=0,
                                        value_learning_rate=1e-2, hidden_sizes=(16,),
                                        value_time_limit=time_limit)
        with trpo_agent.TRPO(factory, config, seed=0) as agent:
            explained[time_limit] = [agent.update()['explained_variance'] for _ in range(10)][-1]
    assert explained[10] > 0.95
    assert explained[0] < 0.1


def test_agent_checkpoint_round_trip(tmp_path):
    path = str(tmp_path / 'trpo.npz')
    agent = _agent(seed=1)
    agent.update()
    agent.update()
    agent.save(path)
    restored = trpo_agent.TRPO.from_checkpoint(path, _FACTORY, num_workers=0)
    assert restored.config == agent.config
    _assert_trees_equal(jax.device_get(restored.learner.state),
                        jax.device_get(agent.learner.state))
    np.testing.assert_array_equal(restored.normalizer.mean, agent.normalizer.mean)
    assert restored.num_steps == 128 and restored.num_updates == 2
    # The restored learner continues exactly like the original on the same batch.
    batch = agent.workers.collect(agent.get_variables(['policy'])[0],
                                  agent.normalizer.params(), 64)
    inputs = _inputs(agent, batch)
    agent.learner.update(inputs)
    restored.learner.update(inputs)
    _assert_trees_equal(jax.device_get(restored.learner.state.policy_params),
                        jax.device_get(agent.learner.state.policy_params))
    # A greedy actor from the agent runs in an EnvironmentLoop.
    result = environment_loop.EnvironmentLoop(_FACTORY(0), restored.actor()).run_episode()
    assert result['episode_length'] == 7


def _inputs(agent, batch):
    from agents.trpo import learning  # pylint: disable=import-outside-toplevel
    norm = agent.normalizer.params()
    normalize = lambda x: np.clip((x - norm.mean) / norm.std, -5, 5).astype(np.float32)
    return learning.LearnerInputs(normalize(batch.observations),
                                  normalize(batch.next_observations),
                                  normalize(batch.observations), batch.actions, batch.rewards,
                                  batch.discounts, batch.ends.astype(np.float32))


def test_actor_from_checkpoint_acts_as_the_restored_agents_actor(tmp_path):
    path = str(tmp_path / 'trpo.npz')
    agent = _agent(seed=2)
    agent.update()
    agent.save(path)
    loaded = trpo_agent.actor_from_checkpoint(path, agent.environment_spec)
    original = agent.actor(deterministic=True)
    observations = np.random.default_rng(0).normal(size=(20, 2)).astype(np.float32) * 3
    np.testing.assert_array_equal(loaded.means(observations), original.means(observations))
    for observation in observations[:3]:
        np.testing.assert_array_equal(loaded.select_action(observation), original.select_action(observation))
    noisy = trpo_agent.actor_from_checkpoint(path, agent.environment_spec, deterministic=False, seed=4)
    assert not np.array_equal(noisy.sample(observations[0]), loaded.sample(observations[0]))
    wider = agent.environment_spec._replace(
        actions=agent.environment_spec.actions.replace(shape=(2,), minimum=[-1, -1], maximum=[1, 1]))
    with pytest.raises(checkpointing.CheckpointError, match='action_size is 1, this agent has 2'):
        trpo_agent.actor_from_checkpoint(path, wider)
    with pytest.raises(checkpointing.CheckpointError, match='missing.npz'):
        trpo_agent.actor_from_checkpoint(str(tmp_path / 'missing.npz'), agent.environment_spec)


def test_agent_restore_rejects_mismatches(tmp_path):
    path = str(tmp_path / 'trpo.npz')
    _agent(hidden_sizes=(8,)).save(path)
    with pytest.raises(checkpointing.CheckpointError, match='hidden_sizes'):
        _agent(hidden_sizes=(16,)).restore(path)
    with pytest.raises(checkpointing.CheckpointError, match='value_time_limit 0 != 7'):
        _agent(hidden_sizes=(8,), value_time_limit=7).restore(path)
    with pytest.raises(checkpointing.CheckpointError, match="holds a 'trpo' agent"):
        checkpointing.load(path, agent='dqn')
    with open(path, 'r+b') as f:
        f.truncate(100)
    with pytest.raises(checkpointing.CheckpointError, match='corrupt'):
        _agent().restore(path)


def test_agent_rejects_discrete_env():
    with pytest.raises(ValueError, match='BoundedArray'):
        trpo_agent.TRPO(toy_envs.MaskedChain, trpo_config.TRPOConfig(num_workers=0))


def test_agent_with_process_workers_updates_and_closes():
    agent = _agent(seed=2, num_workers=2)
    assert isinstance(agent.workers, workers_lib.LocalProcessWorkers)
    with agent:
        metrics = agent.update()
        assert metrics['num_steps'] == 64 and metrics['environment_seconds'] > 0
        assert metrics['mean_kl'] <= 1.5 * agent.config.max_kl
    assert agent.workers.num_workers == 0  # Closed.
