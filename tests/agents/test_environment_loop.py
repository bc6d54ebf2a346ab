"""Tests for agents.environment_loop."""

import pytest

from agents import core
from agents import environment_loop
import toy_envs


class _RightActor(core.Actor):
    """Always moves right in MaskedChain; records calls."""

    def __init__(self):
        self.calls = []

    def select_action(self, observation):
        assert observation['legal_actions'][toy_envs.MaskedChain.RIGHT] == 1
        return toy_envs.MaskedChain.RIGHT

    def observe_first(self, timestep):
        self.calls.append('first')

    def observe(self, action, next_timestep):
        self.calls.append('observe')

    def update(self, wait=False):
        self.calls.append('update')


class _Logger:
    def __init__(self):
        self.rows = []

    def write(self, row):
        self.rows.append(row)


def test_run_episode_figures_and_timing():
    env = toy_envs.MaskedChain(length=5)
    actor, logger, counter = _RightActor(), _Logger(), environment_loop.Counter()
    loop = environment_loop.EnvironmentLoop(env, actor, counter=counter, logger=logger)
    result = loop.run_episode()
    assert result['episode_length'] == 4
    assert result['episode_return'] == 1.0
    assert result['terminated']
    assert result['episodes'] == 1 and result['steps'] == 4
    assert result['actor_seconds'] > 0 and result['environment_seconds'] > 0
    assert result['actor_seconds'] + result['environment_seconds'] <= result['episode_seconds']
    assert actor.calls == ['first'] + ['observe', 'update'] * 4
    assert logger.rows == [result]
    assert loop.run(num_episodes=2) == 8
    assert counter.get_counts() == {'episodes': 3, 'steps': 12}


def test_run_by_steps_finishes_episodes():
    env = toy_envs.MaskedChain(length=5)
    seen = []
    loop = environment_loop.EnvironmentLoop(env, _RightActor())
    assert loop.run(num_steps=5, callback=seen.append) == 8
    assert [r['episode_length'] for r in seen] == [4, 4]


def test_run_rejects_both_limits_and_negatives():
    loop = environment_loop.EnvironmentLoop(toy_envs.MaskedChain(), _RightActor())
    with pytest.raises(ValueError, match='not both'):
        loop.run(num_episodes=1, num_steps=10)
    with pytest.raises(ValueError, match='`num_steps` must be non-negative'):
        loop.run(num_steps=-1)
