"""Tests for DQN: masks, SMDP discounts, double-Q targets, tracing, checkpoints."""

import copy

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import dm_env

from agents import checkpointing
from agents import environment_loop
from agents.dqn import actor as dqn_actor
from agents.dqn import agent as dqn_agent
from agents.dqn import config as dqn_config
from agents.dqn import learning
from agents.dqn import losses
from agents.dqn import networks
from agents.dqn import replay as replay_lib
import toy_envs


class TestMaskedDoubleQ:
    q_tm1 = np.array([1.0, 2.0, 3.0], np.float32)
    q_t_value = np.array([10.0, 20.0, 30.0], np.float32)  # Target network at s_t.
    q_t_selector = np.array([5.0, 1.0, 9.0], np.float32)  # Online network at s_t.

    def test_argmax_over_legal_next_actions(self):
        # Unmasked the selector picks action 2 (9.0); masked, action 0 (5.0).
        td = losses.masked_double_q_learning(self.q_tm1, 1, 0.5, 0.9, self.q_t_value,
                                             self.q_t_selector, np.array([1.0, 1.0, 0.0]))
        np.testing.assert_allclose(td, 0.5 + 0.9 * 10.0 - 2.0, rtol=1e-6)
        td = losses.masked_double_q_learning(self.q_tm1, 1, 0.5, 0.9, self.q_t_value,
                                             self.q_t_selector, np.ones(3))
        np.testing.assert_allclose(td, 0.5 + 0.9 * 30.0 - 2.0, rtol=1e-6)

    def test_termination_ignores_an_empty_mask(self):
        td = losses.masked_double_q_learning(self.q_tm1, 0, 1.0, 0.0, self.q_t_value,
                                             self.q_t_selector, np.zeros(3))
        np.testing.assert_allclose(td, 1.0 - 1.0)

    def test_masked_q_learning_max_over_legal(self):
        td = losses.masked_q_learning(self.q_tm1, 2, 0.0, 0.5, self.q_t_value,
                                      np.array([0.0, 1.0, 0.0]))
        np.testing.assert_allclose(td, 0.5 * 20.0 - 3.0)


def _chain_agent(seed=0, **overrides):
    env = toy_envs.MaskedChain()
    base = dict(learning_starts=50, batch_size=8, target_update_period=20,
                epsilon_decay_steps=100, replay_capacity=500)
    base.update(overrides)
    return env, dqn_agent.DQN(env, dqn_config.DQNConfig(**base), seed=seed)


def test_smdp_discount_used_as_given():
    for use_env_discount, expected in ((True, [0.98, 0.98 ** 2]),
                                       (False, [0.98 * 0.98, 0.98 * 0.98 ** 2])):
        env, agent = _chain_agent(use_env_discount=use_env_discount)
        agent.observe_first(env.reset())
        for action in (env.RIGHT, env.JUMP):
            agent.observe(action, env.step(action))
        stored = agent.replay.sample(64, np.random.default_rng(0))
        by_action = {int(a): float(d) for a, d in zip(stored.a_tm1, stored.discount_t)}
        np.testing.assert_allclose([by_action[env.RIGHT], by_action[env.JUMP]], expected,
                                   rtol=1e-6)


def test_learner_target_uses_env_discount_and_next_mask():
    """The loss equals a hand-built double-Q target on the stored transition."""
    env, agent = _chain_agent()
    nets, state = agent.networks, agent.learner.state
    features = np.eye(16, dtype=np.float32)[[0, 1]]
    transitions = replay_lib.Transitions(
        features_tm1=features[:1], a_tm1=np.array([2], np.int32),
        r_t=np.array([0.25], np.float32), discount_t=np.array([0.98 ** 2], np.float32),
        features_t=features[1:], legal_t=np.array([[0, 1, 0, 1, 0]], np.float32))
    _, td = agent.learner.loss(state.params, state.target_params, transitions)
    q_online_t = np.asarray(nets.q.apply(state.params, features[1:]))[0]
    q_target_t = np.asarray(nets.q.apply(state.target_params, features[1:]))[0]
    best = [1, 3][int(np.argmax(q_online_t[[1, 3]]))]
    q_tm1 = np.asarray(nets.q.apply(state.params, features[:1]))[0, 2]
    np.testing.assert_allclose(td, [0.25 + 0.98 ** 2 * q_target_t[best] - q_tm1], rtol=1e-5)


def test_masked_acting_never_picks_illegal_actions():
    rng = np.random.default_rng(0)
    q = np.array([100.0, -5.0, 3.0, 50.0, 1000.0])  # Illegal 0 and 4 look best.
    legal = np.array([0, 1, 1, 1, 0], np.float32)
    random_picks = {dqn_actor.epsilon_greedy(q, legal, 1.0, rng) for _ in range(2000)}
    assert random_picks == {1, 2, 3}
    assert {dqn_actor.epsilon_greedy(q, legal, 0.0, rng) for _ in range(100)} == {3}
    with pytest.raises(ValueError, match='no legal action'):
        dqn_actor.epsilon_greedy(q, np.zeros(5), 0.5, rng)


def test_agent_actor_respects_env_masks_at_both_epsilons():
    """Untrained nets in the chain env: TELEPORT is never legal, the env raises if taken."""
    for epsilon in (1.0, 0.0):
        env, agent = _chain_agent(epsilon_initial=epsilon, epsilon_final=epsilon,
                                  learning_starts=10 ** 6)
        actions = []
        timestep = env.reset()
        for _ in range(3000):
            if timestep.last():
                timestep = env.reset()
            legal = timestep.observation['legal_actions']
            action = agent.select_action(timestep.observation)
            assert legal[action] == 1
            actions.append(int(action))
            timestep = env.step(action)
        if epsilon == 1.0:
            assert set(actions) == {0, 1, 2, 3}


def test_all_illegal_next_state_with_discount_raises():
    env, agent = _chain_agent()
    timestep = env.reset()
    agent.observe_first(timestep)
    obs = dict(timestep.observation, legal_actions=np.zeros(5, np.float32))
    with pytest.raises(ValueError, match='no legal action but a non-zero discount'):
        agent.observe(1, dm_env.transition(0.0, obs, 0.98))
    agent.observe(1, dm_env.termination(1.0, obs))  # Fine at a termination.


def test_numpy_q_matches_haiku():
    nets = networks.make_networks(6, 4, (64, 64))
    params = networks.init_params(nets, jax.random.PRNGKey(0))
    x = np.random.default_rng(0).normal(size=(9, 6)).astype(np.float32)
    np.testing.assert_allclose(dqn_actor.NumpyQNetwork(jax.device_get(params))(x),
                               nets.q.apply(params, x), atol=1e-5)


def test_sgd_step_compiles_once_and_reduces_loss():
    nets = networks.make_networks(4, 3, (16,))
    learner = learning.DQNLearner(nets, dqn_config.DQNConfig(), jax.random.PRNGKey(0))
    rng = np.random.default_rng(0)
    batch = replay_lib.Transitions(
        rng.normal(size=(64, 4)).astype(np.float32), rng.integers(0, 3, 64).astype(np.int32),
        rng.normal(size=64).astype(np.float32), np.zeros(64, np.float32),
        rng.normal(size=(64, 4)).astype(np.float32), np.ones((64, 3), np.float32))
    first = float(learner.step(batch)['loss'])
    for _ in range(200):
        metrics = learner.step(batch)
    assert learner.num_traces == 1
    assert float(metrics['loss']) < 0.6 * first


def test_per_tensor_gradient_clipping():
    clip = learning.clip_each_by_norm(1.0)
    grads = {'a': jnp.array([3.0, 4.0]), 'b': jnp.array([0.3, 0.4])}
    clipped, _ = clip.update(grads, clip.init(grads))
    np.testing.assert_allclose(clipped['a'], [0.6, 0.8], rtol=1e-6)
    np.testing.assert_allclose(clipped['b'], [0.3, 0.4], rtol=1e-6)


def test_update_schedule_follows_baselines():
    env, agent = _chain_agent(learning_starts=30, target_update_period=20, train_freq=2)
    loop = environment_loop.EnvironmentLoop(env, agent)
    loop.run(num_steps=61)
    steps = agent.num_steps
    expected_sgd = len([t for t in range(31, steps + 1) if t % 2 == 0])
    assert int(agent.learner.state.num_sgd_steps) == expected_sgd
    agent.update()  # Idempotent for the same environment step.
    assert int(agent.learner.state.num_sgd_steps) == expected_sgd
    last_copy = max(t for t in range(31, steps + 1) if t % 20 == 0)
    assert last_copy >= 40
    assert agent.config.epsilon(0) == 1.0 and agent.config.epsilon(10 ** 6) == 0.02
    np.testing.assert_allclose(dqn_config.DQNConfig().epsilon(5000), 1.0 - 0.5 * 0.98)


def test_gradient_steps_multiply_the_updates_per_training_step():
    env, agent = _chain_agent(learning_starts=30, target_update_period=20, train_freq=2, gradient_steps=3)
    environment_loop.EnvironmentLoop(env, agent).run(num_steps=61)
    expected_sgd = 3 * len([t for t in range(31, agent.num_steps + 1) if t % 2 == 0])
    assert int(agent.learner.state.num_sgd_steps) == expected_sgd
    with pytest.raises(ValueError, match='`gradient_steps` must be >= 1'):
        dqn_config.DQNConfig(gradient_steps=0)


def _run_steps(agent, env, timestep, num_steps):
    """Drives agent and env by hand so a run can be split at any step."""
    for _ in range(num_steps):
        if timestep.last():
            timestep = env.reset()
            agent.observe_first(timestep)
        action = agent.select_action(timestep.observation)
        timestep = env.step(action)
        agent.observe(action, timestep)
        agent.update()
    return timestep


def test_resume_continues_identically(tmp_path):
    """Save mid-episode after k steps; the restored agent then matches the original."""
    path = str(tmp_path / 'dqn.npz')
    env, agent = _chain_agent(seed=3)
    timestep = env.reset()
    agent.observe_first(timestep)
    timestep = _run_steps(agent, env, timestep, 117)
    agent.save(path)
    env_copy, timestep_copy = copy.deepcopy(env), timestep

    timestep = _run_steps(agent, env, timestep, 150)
    resumed = dqn_agent.DQN.from_checkpoint(path, toy_envs.MaskedChain(), seed=999)
    _run_steps(resumed, env_copy, timestep_copy, 150)

    jax.tree.map(np.testing.assert_array_equal, jax.device_get(agent.learner.state),
                 jax.device_get(resumed.learner.state))
    assert resumed.num_steps == agent.num_steps == 267
    assert int(resumed.learner.state.num_sgd_steps) == 267 - 50
    np.testing.assert_array_equal(resumed.replay.state()['a_tm1'], agent.replay.state()['a_tm1'])


def test_restore_rejects_other_shapes_and_kinds(tmp_path):
    path = str(tmp_path / 'dqn.npz')
    _, agent = _chain_agent()
    agent.save(path)
    other = dqn_agent.DQN(toy_envs.MaskedChain(length=8), agent.config)
    with pytest.raises(checkpointing.CheckpointError, match='feature_size is 16'):
        other.restore(path)
    with pytest.raises(checkpointing.CheckpointError, match="holds a 'dqn' agent"):
        checkpointing.load(path, agent='trpo')
    _, wider = _chain_agent(hidden_sizes=(32,))
    with pytest.raises(checkpointing.CheckpointError, match='expected'):
        wider.restore(path)


def test_config_validation():
    with pytest.raises(ValueError, match='`batch_size` must be >= 1, got 0'):
        dqn_config.DQNConfig(batch_size=0)
    with pytest.raises(ValueError, match='`epsilon_final` must be in'):
        dqn_config.DQNConfig(epsilon_final=2.0)
