"""Reference success rates on each task: random actions, the scripted controllers and the shipped policies.

A benchmark needs figures to beat. For the three subtasks each policy acts in the concept's own task;
for `grasp_and_stack`, random actions act in the task, and the scripted and learned concepts in the
two-level network with its fixed rules (`library.build('multilevel', ...)`).
"""

from typing import Dict

import numpy as np

from agents import core
from cnrl_suite import evaluation
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import scripted
import tasks

POLICIES = ('random', 'scripted', 'learned')
# Recorded hand-offs are how the shipped Stack trained; its card is on the task's own starts.
_TRAINING_ONLY = ('recorded_starts', 'recorded_start_share')


class _Acting(core.Actor):
    """An actor that only acts: nothing to learn from what it observes."""

    def observe_first(self, timestep):
        del timestep  # Unused.

    def observe(self, action, next_timestep):
        del action, next_timestep  # Unused.

    def update(self, wait: bool = False):
        del wait  # Unused.


class RandomActor(_Acting):
    """Uniform random actions within the action spec's bounds."""

    def __init__(self, action_spec, seed: int):
        self._spec, self._rng = action_spec, np.random.default_rng(seed)

    def select_action(self, observation):
        del observation  # Unused.
        return self._rng.uniform(self._spec.minimum, self._spec.maximum).astype(self._spec.dtype)


class ScriptedActor(_Acting):
    """A scripted controller acting from the task's world state, planned again at every episode start."""

    def __init__(self, environment, controller):
        self._environment, self._controller = environment, controller

    def select_action(self, observation):
        del observation  # Unused: the controller reads the world state.
        return self._controller(self._environment.task.world_state)

    def observe_first(self, timestep):
        del timestep  # Unused.
        self._controller.reset(self._environment.task.world_state)


def learned_overrides(task: str) -> dict:
    """The config the shipped policy of subtask `task` acts in: its training's, on the task's own starts."""
    return {k: v for k, v in learned.trained_overrides(learned.WEIGHTS_DIR, task).items()
            if k not in _TRAINING_ONLY}


def subtask_actor(task: str, policy: str, environment, seed: int):
    """`policy`'s actor for subtask `task` in `environment` (for 'learned', loaded with
    `learned_overrides(task)`): uniform random actions, the task's scripted controller, or the shipped
    TRPO policy without exploration."""
    if policy == 'random':
        return RandomActor(environment.action_spec(), seed)
    if policy == 'scripted':
        return ScriptedActor(environment, scripted.CONTROLLERS[task]())
    return learned.load_trpo_actor(f'{learned.WEIGHTS_DIR}/{task}.npz', task, learned_overrides(task))


def _subtask(task: str, policy: str, episodes: int, seed: int) -> evaluation.ConceptEvaluation:
    environment = tasks.load(task, seed=seed, **(learned_overrides(task) if policy == 'learned' else {}))
    actor = subtask_actor(task, policy, environment, seed)
    return evaluation.evaluate_concept(actor, task, episodes, seed, environment=environment)


def success_rate(task: str, policy: str, episodes: int = 100, seed: int = 0) -> float:
    """The share of `episodes` episodes of `task` that `policy` (one of `POLICIES`) succeeds in."""
    if task not in tasks.TASKS or policy not in POLICIES:
        raise ValueError(f'`task` must be one of {", ".join(tasks.TASKS)} and `policy` one of '
                         f'{", ".join(POLICIES)}; got {task!r} and {policy!r}')
    if task != 'grasp_and_stack' or policy == 'random':
        return _subtask(task, policy, episodes, seed).success_rate
    network = library.build('multilevel', policy)
    return evaluation.evaluate_network(network, episodes, seed).success_rate


def success_table(episodes: int = 100, seed: int = 0) -> Dict[str, Dict[str, float]]:
    """{task: {policy: success rate}} over every task and policy."""
    return {task: {policy: success_rate(task, policy, episodes, seed) for policy in POLICIES}
            for task in tasks.TASKS}
