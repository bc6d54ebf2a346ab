"""The Gymnasium environments: every task and the selector pass Gymnasium's checker, seeded resets
give the task's own starts, and episodes end as the task says."""

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip('gymnasium')
from gymnasium.utils import env_checker  # pylint: disable=wrong-import-position

import cnrl_suite  # pylint: disable=wrong-import-position
from cnrl_suite import gym_envs  # pylint: disable=wrong-import-position


def _check(env):
    with warnings.catch_warnings():  # Unbounded observations and joint-range actions are warned about.
        warnings.simplefilter('ignore', UserWarning)
        env_checker.check_env(env)


@pytest.mark.parametrize('task', sorted(gym_envs.TASK_IDS))
def test_every_task_passes_the_checker_and_seeded_resets_give_its_own_starts(task):
    env = gymnasium.make(gym_envs.TASK_IDS[task], render_mode='rgb_array')
    _check(env)  # Resets, steps and renders it, seeded and not.
    for seed in (5, 5, 123):  # After episodes have run, too (Stack forms its grasps on its first reset).
        observation, info = env.reset(seed=seed)
        expected = cnrl_suite.load(task, seed=seed).reset().observation
        assert observation.keys() == expected.keys() and info['outcome'] is None
        for key, value in expected.items():
            np.testing.assert_array_equal(observation[key], value, key)
        assert env.observation_space.contains(observation)
    assert env.render().shape == (240, 320, 3)
    env.close()
    env.close()


def test_flattened_observations_are_float32_and_episodes_end_as_the_task_says():
    env = gymnasium.make('cnrl_suite/Orient-v0', flatten=True)
    _check(env)
    observation, _ = env.reset(seed=0)
    assert observation.dtype == np.float32 and env.observation_space.shape == observation.shape
    spec = cnrl_suite.load('orient').action_spec()  # The arm's six joint velocities.
    assert env.action_space.shape == spec.shape == (6,) and env.action_space.dtype == spec.dtype
    np.testing.assert_array_equal(env.action_space.high, spec.maximum)
    ends = []
    for episode in range(3):
        env.reset(seed=episode)
        terminated = truncated = False
        steps = 0
        while not (terminated or truncated):
            _, reward, terminated, truncated, info = env.step(env.action_space.sample())
            steps += 1
            assert isinstance(reward, float)
        ends.append((info['outcome'], terminated, truncated, steps))
    for outcome, terminated, truncated, steps in ends:
        assert truncated == (outcome == 'time_limit') and terminated == (outcome != 'time_limit')
        assert steps <= 50
    env.close()


def test_make_keyword_arguments_are_the_task_config_and_bad_ones_are_named():
    env = gymnasium.make('cnrl_suite/Lift-v0', lift_height=0.08)
    assert env.unwrapped.task.definition.config.lift_height == 0.08
    env.close()
    with pytest.raises(ValueError, match='lift_heigth'):
        gymnasium.make('cnrl_suite/Lift-v0', lift_heigth=0.08)
    with pytest.raises(ValueError, match="`camera` must be one of"):
        gymnasium.make('cnrl_suite/Lift-v0', camera='top')
    front = gymnasium.make('cnrl_suite/Lift-v0', render_mode='rgb_array')
    side = gymnasium.make('cnrl_suite/Lift-v0', render_mode='rgb_array', camera='side')
    front.reset(seed=1)
    side.reset(seed=1)
    assert not np.array_equal(front.render(), side.render())


def test_the_selector_passes_the_checker_and_its_decisions_say_their_steps():
    env = gymnasium.make('cnrl_suite/Selector-v0')  # The root, the paper's no-op variant: every choice legal.
    _check(env)
    first, info = env.reset(seed=3)
    again, _ = gymnasium.make('cnrl_suite/Selector-v0').reset(seed=3)
    np.testing.assert_array_equal(first, again)
    assert first.dtype == np.float32 and info['action_mask'].all()
    assert env.unwrapped.children == ['staging_1', 'grasp', 'staging_2', 'stack']
    env.close()


def test_with_masks_a_masked_choice_is_refused_and_steps_add_up_to_the_episode():
    env = gymnasium.make('cnrl_suite/Selector-v0', invalid_child='mask').unwrapped
    env.reset(seed=4)
    mask = env.action_masks()
    assert mask.dtype == bool and mask.tolist() == [True, False, False, False]  # Only Staging-1 at first.
    with pytest.raises(ValueError, match="chose 'grasp', which is masked out"):
        env.step(1)
    env.reset(seed=4)
    steps, done, decisions = 0, False, 0
    start = env._loop.env_steps  # pylint: disable=protected-access
    while not done:
        _, _, terminated, truncated, info = env.step(int(np.flatnonzero(env.action_masks())[0]))
        steps, decisions, done = steps + info['env_steps'], decisions + 1, terminated or truncated
    assert steps == env._loop.env_steps - start and steps > decisions  # pylint: disable=protected-access
    assert info['outcome'] == 'success'  # The first legal child each time is the rule's order.
