"""Failed-start replay: a failed start comes back exactly, once per failure; successes never do."""

import numpy as np
import pytest

from cnrl_suite.training import concept as concept_training
import tasks
from tasks import lift
from tasks.shared import start_replay


class _Draws:
    """A random state whose uniform() draws are given; randint picks the first index."""

    def __init__(self, *uniforms):
        self._uniforms = list(uniforms)

    def uniform(self):
        return self._uniforms.pop(0)

    def randint(self, high):
        del high  # Unused.
        return 0


def _run_to_the_end(env, timestep):
    """Steps `env` from `timestep` with a zero action until its episode ends; returns how it ended."""
    action = np.zeros(env.action_spec().shape)
    while not timestep.last():
        timestep = env.step(action)
    return env.task.outcome


def test_a_failed_start_is_replayed_exactly_and_then_leaves_the_buffer():
    env = tasks.load('lift', seed=0)
    physics = env.physics
    replay = start_replay.FailedStartReplay(share=0.5)
    draws, start_state = [], lift.start_state(lift.LiftConfig())
    starts_random_state = np.random.RandomState(0)
    draw = lambda: draws.append(1) or start_state(physics, env.task.world, env.task.poser,
                                                  starts_random_state)
    assert not replay.start(physics, _Draws(), None, draw)  # Nothing stored: the task draws.
    first = physics.data.qpos.copy()
    assert not replay.start(physics, _Draws(0.9), tasks.Outcome.TIME_LIMIT, draw)  # 0.9 > share.
    assert len(replay) == 1
    assert replay.start(physics, _Draws(0.1), tasks.Outcome.PRISM_LEFT_CYLINDER, draw)
    np.testing.assert_array_equal(physics.data.qpos, first)
    assert len(draws) == 2 and replay.replays == 1
    # The second start failed too (filed), the replayed one is out until it fails again.
    assert len(replay) == 1
    assert not replay.start(physics, _Draws(0.9), tasks.Outcome.SUCCESS, draw)
    assert len(replay) == 1  # The replayed start succeeded: not filed again.


def test_training_environment_replays_only_when_asked():
    plain = concept_training.training_environment('lift', {}, 0.0, seed=0)
    assert plain.task.start_replay is None
    env = concept_training.training_environment('lift', {}, 0.99, seed=0)
    assert env.task.start_replay.share == 0.99
    timestep = env.reset()
    failed_start = env.physics.data.qpos.copy()
    assert _run_to_the_end(env, timestep) is not tasks.Outcome.SUCCESS  # Zero actions lift nothing.
    timestep = env.reset()  # With share 0.99 this seed's reset replays the failed start.
    assert env.task.start_replay.replays == 1
    np.testing.assert_array_equal(env.physics.data.qpos, failed_start)
    np.testing.assert_array_equal(timestep.observation['pinch_to_prism'],
                                  env.task.world_state.prism_pos - env.task.world_state.pinch_pos)


@pytest.mark.parametrize('share', [0.0, 1.0, -0.1])
def test_shares_outside_the_open_interval_are_refused(share):
    with pytest.raises(ValueError, match='share of resets'):
        start_replay.FailedStartReplay(share)
