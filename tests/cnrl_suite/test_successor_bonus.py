"""The successor bonus: paid at a success exactly when the network, run on from there, succeeds in time."""

import pytest

from cnrl_suite import handoff_starts
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import successor_bonus
from cnrl_suite.training import concept as concept_training
import tasks
from tasks.shared import recorded_starts
from tasks.shared.concept import Outcome

_SCRIPTED = dict(concepts='scripted')  # No checkpoints to load: the mechanics alone.
_BONUS = 7.0


def _lift_end_in_network(seed):
    """The scripted network's episode at `seed`: the physics state where Lift first succeeds, the step
    it succeeds at, and the episode's length and success."""
    loop = hierarchy.HierarchicalLoop(library.build('multilevel', 'scripted'),
                                      tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    ends = []

    class _LiftEnds:
        def write(self, event):
            if event['kind'] == 'step' and not ends and any(
                    t.concept == 'lift' and t.reason is Outcome.SUCCESS for t in event['record'].terminations):
                ends.append((recorded_starts.physics_state(loop.environment.physics), event['record'].step))

    loop.logger = _LiftEnds()
    summary = loop.run_episode()
    (state, step), = ends
    return state, step, summary.env_steps, summary.success


def test_the_network_run_on_from_a_lift_end_succeeds_with_the_steps_its_episode_had_left():
    state, lift_step, episode_steps, success = _lift_end_in_network(seed=4)
    assert success
    bonus = successor_bonus.SuccessorBonus(handoff_starts.NetworkHandoffs('lift', **_SCRIPTED), _BONUS)
    environment = tasks.load('lift', seed=0)
    check = bonus.apply(environment).task.success_bonus
    steps_left = episode_steps - lift_step
    assert check.network_succeeds(state, steps_left + 5)
    assert not check.network_succeeds(state, steps_left // 2)  # Short of the steps it needs.
    assert (check.runs, check.successes) == (2, 1)


def _scripted_lift_episode(environment):
    """Rewards of one episode of the scripted Lift in `environment`, and how it ended."""
    lift = library.build('multilevel', 'scripted')['lift']
    environment.reset()
    rewards = []
    context = lift.begin(environment.task.world_state)
    while True:
        action = lift.policy(lift.state_transform(environment.task.world_state, context))  # Lift's own five.
        timestep = environment.step(action)
        rewards.append(timestep.reward)
        if timestep.last():
            return rewards, environment.task.outcome


def test_only_a_successful_last_step_gains_the_bonus_and_only_when_the_network_succeeds_after():
    handoffs = handoff_starts.NetworkHandoffs('lift', **_SCRIPTED)
    plain, outcome = _scripted_lift_episode(concept_training.training_environment('lift', {}, seed=3,
                                                                                  handoffs=handoffs))
    environment = concept_training.training_environment('lift', {}, seed=3, handoffs=handoffs,
                                                        successor_bonus=_BONUS)
    rewarded, outcome_again = _scripted_lift_episode(environment)
    check = environment.task.success_bonus
    assert outcome is outcome_again is Outcome.SUCCESS and (check.runs, check.successes) == (1, 1)
    assert rewarded[:-1] == plain[:-1]  # The same episode: the start is the network's, drawn alike.
    assert rewarded[-1] - plain[-1] == _BONUS
    unusable = concept_training.training_environment('lift', {}, seed=3, handoffs=handoffs,
                                                     successor_bonus=_BONUS)
    unusable.task.success_bonus.network_succeeds = lambda state, steps_left: False  # The network fails after.
    assert _scripted_lift_episode(unusable)[0] == plain
    assert environment.task.start_state.steps_before_start > 0  # The hand-off's steps count.


def test_a_task_without_the_bonus_never_runs_the_network_on():
    environment = tasks.load('lift', seed=0)
    assert environment.task.success_bonus is None


@pytest.mark.parametrize('concept, fields, message', [
    ('stack', dict(network_handoffs=1.0, successor_bonus=5.0), "'stack' has no successor"),
    ('lift', dict(successor_bonus=5.0), 'set network_handoffs as well'),
    ('lift', dict(network_handoffs=1.0, successor_bonus=-1.0), 'successor_bonus'),
])
def test_bad_successor_bonuses_are_refused(concept, fields, message):
    with pytest.raises(ValueError, match=message):
        concept_training.ConceptTrainingConfig(concept, steps=1, **fields)


def test_a_bonus_rewards_only_its_own_concepts_task():
    bonus = successor_bonus.SuccessorBonus(handoff_starts.NetworkHandoffs('orient', **_SCRIPTED), _BONUS)
    with pytest.raises(ValueError, match="successor bonus for 'orient' cannot reward the task of 'lift'"):
        bonus.apply(tasks.load('lift', seed=0))


def test_the_bonus_is_part_of_a_runs_settings_and_evaluations_go_without_it():
    config = concept_training.ConceptTrainingConfig('lift', steps=1, network_handoffs=1.0, successor_bonus=5.0)
    assert config.settings(0, config.base_trpo_config())['successor_bonus'] == 5.0
    evaluation_env = config.environment_factory(training=False)(seed=0)
    assert evaluation_env.task.success_bonus is None
    assert config.environment_factory()(seed=0).task.success_bonus is not None
