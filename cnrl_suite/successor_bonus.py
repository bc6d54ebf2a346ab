"""A success bonus for a concept that ends where the rest of its network goes on to succeed.

In the spirit of Adversarial Skill Chaining (Lee et al., 2021), whose skills are rewarded for ending in
states their successor starts well from: when a concept's training episode succeeds, the network over
frozen concepts runs on from that physics state (its selectors pick what follows, as from a start of
the full task) and the concept's last reward gains `bonus` if the network completes the full task
within the steps the episode has left of the full task's limit. The successor's success is measured by
running it, not estimated: a concept trained on the network's live hand-offs
(`cnrl_suite.handoff_starts`) then learns which of its successful endings the concepts after it can use.

    handoffs = NetworkHandoffs('lift', share=1.0)
    environment = SuccessorBonus(handoffs, bonus=50.0).apply(handoffs.apply(tasks.load('lift', seed=0)))

The steps the network took before the episode's start count against the limit for a hand-off
(`HandoffStarts.steps_before_start`); a start of the concept's own task counts none, and a replayed
failed start (`replay_failed_starts`) those of the hand-off drawn last.
"""

import dataclasses

from cnrl_suite import handoff_starts
from cnrl_suite import hierarchy
from tasks.shared import configs
from tasks.shared import recorded_starts
from tasks.shared.concept import Outcome

# Concepts the network goes on after: Stack's success is the full task's, so it has no successor.
CONCEPTS_WITH_SUCCESSORS = ('orient', 'lift')


@dataclasses.dataclass(frozen=True)
class SuccessorBonus:
    """What a successful ending earns when `handoffs`' network, run on from it, succeeds.

    Picklable, so that rollout workers build their own network.
    """
    handoffs: handoff_starts.NetworkHandoffs
    bonus: float

    FIELD_BOUNDS = dict(bonus=configs.POSITIVE)

    def __post_init__(self):
        configs.check_fields(self)
        if self.handoffs.concept not in CONCEPTS_WITH_SUCCESSORS:
            raise ValueError(f'{self.handoffs.concept!r} has no successor in the network: its success ends '
                             f'the full task (a successor bonus rewards one of {CONCEPTS_WITH_SUCCESSORS})')

    def apply(self, environment):
        """`environment` (the concept's task, loaded) with the bonus on its successful last steps."""
        if environment.task.definition.name != self.handoffs.concept:
            raise ValueError(f'a successor bonus for {self.handoffs.concept!r} cannot reward the task of '
                             f'{environment.task.definition.name!r}')
        environment.task.set_success_bonus(_NetworkSucceeds(self, environment.task))
        return environment


class _NetworkSucceeds:
    """`bonus(physics, steps_taken)`: the bonus if the network run on from `physics` succeeds."""

    def __init__(self, successor_bonus: SuccessorBonus, task):
        self._config = successor_bonus
        self._task = task
        self._loop = None  # Built at the first success, in the process that steps the task.
        self.runs = 0  # Continuations run, and how many of them succeeded.
        self.successes = 0

    def __call__(self, physics, steps_taken: int) -> float:
        start = getattr(self._task.start_state, 'steps_before_start', 0)
        steps_left = self.loop().environment.task.definition.step_limit - start - steps_taken
        succeeded = steps_left > 0 and self.network_succeeds(recorded_starts.physics_state(physics), steps_left)
        return self._config.bonus if succeeded else 0.0

    def network_succeeds(self, state, steps_left: int) -> bool:
        """Whether the network, started at physics `state`, succeeds within `steps_left` steps."""
        loop = self.loop()
        loop.environment.task.set_start_state(_Restore(state))
        loop.reset()
        loop.advance(max_steps=steps_left)
        self.runs += 1
        succeeded = loop.episode_over and loop.outcome is Outcome.SUCCESS
        self.successes += succeeded
        return succeeded

    def loop(self) -> hierarchy.HierarchicalLoop:
        if self._loop is None:  # Its own: the loop that draws the hand-offs keeps the full task's starts.
            self._loop = handoff_starts.new_network_loop(self._config.handoffs)
        return self._loop


class _Restore:
    """A start drawer that sets the physics to one saved state."""

    def __init__(self, state):
        self._state = state

    def __call__(self, physics, world, poser, random_state):
        del world, poser, random_state  # Unused: the start is the saved state.
        recorded_starts.restore_state(physics, self._state)
