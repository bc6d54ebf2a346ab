"""The soak counts what it is there to find, goes on after an exception, and its launcher says so."""

import math

import pytest

from cnrl_suite import soak
from launch import soak as soak_launcher
from tasks import orient
from tasks.shared import concept_task


def test_random_actions_soak_every_task_without_a_problem():
    results = soak.soak('random', episodes=3, seed=0)
    assert list(results) == ['orient', 'lift', 'stack', 'grasp_and_stack']
    assert all(counts.episodes == 3 and counts.steps >= 3 for counts in results.values())
    assert results['grasp_and_stack'].steps == 3 * 150  # Random actions never end it early.
    assert soak.total_problems(results) == 0


def test_the_concepts_soak_in_their_tasks_and_in_the_network():
    results = soak.soak('scripted', episodes=2, seed=1)
    assert list(results) == ['orient', 'lift', 'stack', soak.NETWORK]
    assert soak.total_problems(results) == 0


@pytest.mark.parametrize('reward, counted', [(math.nan, 'non_finite'), (1e6, 'reward_out_of_bounds')])
def test_bad_rewards_are_counted_at_every_step(monkeypatch, reward, counted):
    monkeypatch.setattr(concept_task.ConceptTask, 'get_reward', lambda self, physics: reward)
    counts = soak.soak('random', episodes=2, seed=0)['orient']
    assert getattr(counts, counted) == counts.steps > 0


def test_an_exception_ends_its_episode_and_the_soak_goes_on(monkeypatch):
    calls = {'n': 0}
    original = orient.OrientConcept.reward

    def failing_now_and_then(self, world, context, t):
        calls['n'] += 1
        if calls['n'] % 7 == 0:
            raise FloatingPointError('injected')
        return original(self, world, context, t)

    monkeypatch.setattr(orient.OrientConcept, 'reward', failing_now_and_then)
    counts = soak.soak('random', episodes=5, seed=0)['orient']
    assert counts.episodes == 5 and 1 <= counts.exceptions <= 5
    assert counts.messages[0] == 'FloatingPointError: injected'


def test_the_launcher_exits_nonzero_on_a_problem(monkeypatch, capsys):
    assert set(soak_launcher.main(['--episodes', '1', '--policy', 'random'])) >= {'orient', 'grasp_and_stack'}
    monkeypatch.setattr(concept_task.ConceptTask, 'get_reward', lambda self, physics: math.inf)
    with pytest.raises(SystemExit) as exit_:
        soak_launcher.main(['--episodes', '1', '--policy', 'random'])
    assert exit_.value.code == 1
    assert 'problems in 4 episodes (random policy, --seed 0)' in capsys.readouterr().out
