"""Where a step's time goes: exclusive timers, and the profile `launch.bench_env --profile` prints."""

import json

import numpy as np
import pytest

from cnrl_suite import benchmark
from cnrl_suite import step_profile
from launch import bench_env
import tasks


class _Clock:
    """A clock that moves only when told: timings with exact expectations."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class _Work:
    def __init__(self, clock):
        self.clock = clock

    def outer(self):
        self.clock.now += 1.0
        self.inner()
        self.clock.now += 2.0

    def inner(self):
        self.clock.now += 10.0

    def reset(self):
        self.clock.now += 5.0
        self.inner()


def test_nested_calls_count_their_time_once_in_themselves():
    clock = _Clock()
    work = _Work(clock)
    timers = step_profile._ExclusiveTimers(opaque=('reset',), clock=clock)
    timers.wrap(work, 'outer', 'outer')
    timers.wrap(work, 'inner', 'inner')
    timers.wrap(work, 'reset', 'reset')
    work.outer()
    work.inner()
    assert dict(timers.seconds) == {'outer': 3.0, 'inner': 20.0}
    assert dict(timers.calls) == {'outer': 1, 'inner': 2}
    work.reset()  # Opaque: the inner call inside it is the reset's time, though counted.
    assert timers.seconds['reset'] == 15.0 and timers.seconds['inner'] == 20.0
    assert timers.calls['inner'] == 3


def test_a_timed_call_that_raises_still_counts():
    clock = _Clock()

    class Failing:
        def run(self):
            clock.now += 4.0
            raise RuntimeError('physics diverged')

    failing = Failing()
    timers = step_profile._ExclusiveTimers(clock=clock)
    timers.wrap(failing, 'run', 'run')
    with pytest.raises(RuntimeError, match='physics diverged'):
        failing.run()
    assert timers.seconds['run'] == 4.0 and timers._stack == []


def test_profile_parts_add_up_to_the_step_and_time_the_shipped_policy():
    orient = step_profile.profile_task('orient', steps=150, seed=1)
    full = step_profile.profile_task('grasp_and_stack', steps=150, seed=1)
    for profile in (orient, full):
        assert set(profile['us_per_step']) == set(step_profile.PARTS)
        assert sum(profile['us_per_step'].values()) == pytest.approx(profile['total_us'])
        assert sum(profile['share'].values()) == pytest.approx(1.0)
        for part in ('physics', 'world snapshot', 'features', 'terminals', 'action', 'observation dict',
                     'step (rest)', 'reset'):
            assert profile['us_per_step'][part] > 0, part
        assert 0 < step_profile.python_share(profile) < 1
        assert profile['resets'] >= 1 and profile['steps'] == 150
        assert profile['ik_solves_per_reset'] >= 1.0  # Every start poses the arm by IK, once or more.
    assert orient['policy_us'] > 0 and full['policy_us'] is None  # No single policy acts in the full task.
    table = step_profile.format_profiles({'orient': orient, 'grasp_and_stack': full})
    assert 'world snapshot' in table and 'shipped policy' in table and 'IK solves a reset' in table


def test_profile_refuses_bad_arguments():
    with pytest.raises(ValueError, match="unknown task 'pour'"):
        step_profile.profile_task('pour')
    with pytest.raises(ValueError, match='`steps` must be positive'):
        step_profile.profile_task('orient', steps=0)


def test_bench_env_profile_prints_and_writes_the_parts(tmp_path, capsys):
    out = tmp_path / 'profile.json'
    bench_env.main(['--profile', '--tasks', 'lift', '--steps', '100', '--json', str(out)])
    printed = capsys.readouterr().out
    assert 'physics' in printed and 'lift' in printed
    written = json.loads(out.read_text())
    assert set(written) == {'lift'} and written['lift']['steps'] == 100


def test_the_benchmark_times_the_physics_call_and_then_puts_back_what_was_there():
    env = tasks.load('orient', seed=0)
    env.reset()
    action = np.zeros(env.action_spec().shape)
    with benchmark._timed_physics(env) as seconds:  # pylint: disable=protected-access
        env.step(action)
        after_one = seconds[0]
        env.step(action)
    assert 0 < after_one < seconds[0]
    assert '_step_physics' not in vars(env)  # The class's own method again.
    calls = []
    env._step_physics = lambda: calls.append(1)  # pylint: disable=protected-access
    with benchmark._timed_physics(env):  # pylint: disable=protected-access
        env.step(action)
    assert calls == [1] and env._step_physics() is None and calls == [1, 1]  # pylint: disable=protected-access
    env.close()
