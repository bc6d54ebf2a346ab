"""Reference policies on the tasks: random, scripted and the shipped learned ones."""

import os
import subprocess
import sys

import numpy as np
import pytest

from cnrl_suite import baselines
import tasks

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_random_actions_are_seeded_and_within_bounds():
    spec = tasks.load('lift', seed=0).action_spec()
    first = [baselines.RandomActor(spec, seed=3).select_action(None) for _ in range(2)]
    np.testing.assert_array_equal(first[0], first[1])  # The same seed, the same first action.
    actor = baselines.RandomActor(spec, seed=3)
    actions = np.array([actor.select_action(None) for _ in range(200)])
    assert actions.shape == (200,) + spec.shape and actions.dtype == spec.dtype
    assert (actions >= spec.minimum).all() and (actions <= spec.maximum).all()


def test_the_scripted_orient_succeeds_where_random_actions_do_not():
    assert baselines.success_rate('orient', 'scripted', episodes=3, seed=0) == 1.0
    assert baselines.success_rate('orient', 'random', episodes=3, seed=0) == 0.0


def test_unknown_tasks_and_policies_are_refused():
    with pytest.raises(ValueError, match="got 'pour' and 'random'"):
        baselines.success_rate('pour', 'random')
    with pytest.raises(ValueError, match="policy` one of random, scripted, learned; got 'lift' and 'greedy'"):
        baselines.success_rate('lift', 'greedy')


def test_the_launcher_prints_every_task_and_policy(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'launch.baselines', '--episodes', '1', '--json',
                             str(tmp_path / 'b.json')], cwd=_REPO, check=True, capture_output=True,
                            text=True, timeout=600)
    rows = [line for line in result.stdout.splitlines() if line.startswith('| `')]
    assert [row.split('`')[1] for row in rows] == list(tasks.TASKS)
    assert 'orient: observation ' in result.stdout and 'action (6,)' in result.stdout
