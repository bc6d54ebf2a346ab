"""The scripted Orient and Lift taking over from a learned Orient that has not reached its goal in time.

Where the learned Orient succeeds it does so within 17 steps (all 401 such activations in 400 episodes at
seed 5000); where it has not by step 20 it hovers 1-3 cm off its goal until its 50-step limit, and again
when Grasp chooses it once more, and the episode runs out of steps. The scripted Orient, planned from where
the learned one stands, reaches the goal in the 30 steps left. The learned Lift started from there (the
wrist as IK turned it, which Lift was never trained from) takes the hand away from the prism, so the
scripted Lift follows it. Measured in docs/experiments.md, "Version 0.24".
"""

import dataclasses

from cnrl_suite import concepts
from tasks.shared import configs

# Context keys: whether the scripted concept acts for the rest of the activation, and the steps so far.
_TAKEN_OVER, _STEPS = 'taken_over', 'takeover_steps'


@dataclasses.dataclass(frozen=True)
class TakeoverConfig:
    """When the scripted Orient takes over."""

    # Steps of an activation the learned Orient has to succeed before the scripted one acts instead. Choice:
    # the most a learned Orient took to succeed (17) and a margin, the scripted one left 30 of its 50.
    patience: int = 20

    FIELD_BOUNDS = dict(patience=configs.COUNT)

    def __post_init__(self):
        configs.check_fields(self)


class OrientTakenOver(concepts.ControlConcept):
    """The learned Orient for `patience` steps of an activation, then the scripted one from where it is."""

    def __init__(self, learned: concepts.ControlConcept, scripted: concepts.ControlConcept,
                 config: TakeoverConfig = TakeoverConfig()):
        _check_pair(learned, scripted)
        super().__init__(**concepts.looking_like(learned))
        self.learned, self.scripted, self.config = learned, scripted, config
        self.last_taken_over = False  # Whether this episode's latest activation was taken over.

    def begin_episode(self):
        self.last_taken_over = False

    def begin(self, world):
        self.last_taken_over = False
        context = dict(self.learned.begin(world))
        context[_STEPS], context[_TAKEN_OVER] = 0, False
        return context

    def act(self, world, context):
        context[_STEPS] += 1
        if not context[_TAKEN_OVER] and context[_STEPS] > self.config.patience:
            self.scripted.begin(world)  # The controller plans from here; the activation's context stays.
            context[_TAKEN_OVER] = self.last_taken_over = True
        node = self.scripted if context[_TAKEN_OVER] else self.learned
        return node.act(world, context)


class LiftAfterTakeover(concepts.ControlConcept):
    """The learned Lift, or the scripted one where the latest Orient of the episode was taken over."""

    def __init__(self, learned: concepts.ControlConcept, scripted: concepts.ControlConcept,
                 orient: OrientTakenOver):
        _check_pair(learned, scripted)
        super().__init__(**concepts.looking_like(learned))
        self.learned, self.scripted, self._orient = learned, scripted, orient

    def begin(self, world):
        node = self.scripted if self._orient.last_taken_over else self.learned
        context = dict(node.begin(world))
        context[_TAKEN_OVER] = node is self.scripted
        return context

    def act(self, world, context):
        node = self.scripted if context[_TAKEN_OVER] else self.learned
        return node.act(world, context)


def _check_pair(learned, scripted):
    if learned.kind != 'learned' or scripted.kind != 'scripted':
        raise ValueError(f'a takeover needs a learned concept and a scripted one, got {learned.kind} '
                         f'{learned.name!r} and {scripted.kind} {scripted.name!r}')
    if learned.name != scripted.name:
        raise ValueError(f'a takeover needs one concept twice, got {learned.name!r} and {scripted.name!r}')


def taken_over(learned_orient, scripted_orient, learned_lift, scripted_lift,
               config: TakeoverConfig = TakeoverConfig()):
    """(Orient, Lift): the learned ones with the scripted ones taking over as the module says."""
    orient = OrientTakenOver(learned_orient, scripted_orient, config)
    return orient, LiftAfterTakeover(learned_lift, scripted_lift, orient)
