"""A concept's task started where a concept network hands the concept over, made afresh at each reset.

Recorded hand-offs (`tasks.shared.recorded_starts`) froze the network that made them: retrain the
concept before, and the states the network hands over move while the file stays. Here the concept's
training task runs the network itself at the start of an episode: the frozen concepts and selectors
act from the full task's start until a selector starts the concept, and the task takes that physics
state as its start. The concept's episode is then its own task's (its reward, terminals and step
limit), so its TRPO samples are the network's activations of it; what the network would do after the
concept ends is never run.

    handoffs = NetworkHandoffs('stack', share=0.5, weights_dir='runs/weights')
    environment = handoffs.apply(tasks.load('stack', seed=0))
"""

import dataclasses
from typing import Optional

from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
import tasks
from tasks.shared import configs
from tasks.shared import recorded_starts

# Episodes of the network a reset tries before it gives up on the concept ever starting.
MAX_TRIES = 50


@dataclasses.dataclass(frozen=True)
class NetworkHandoffs:
    """Which network hands `concept` over, and for which share of its task's resets.

    The network is `library.build(network, concepts, weights_dir=weights_dir)` with its fixed selector
    rules, masking children outside their deployment regions as deployed; learned concepts come from
    `weights_dir` (default the shipped weights). Picklable, so that rollout workers build their own.
    """
    concept: str
    share: float = 1.0
    weights_dir: Optional[str] = None
    network: str = 'multilevel'
    concepts: str = 'learned'

    FIELD_BOUNDS = dict(concept=configs.one_of(*learned.CONTROL_CONCEPTS),
                        share=configs.Bound(0.0, 1.0, low_open=True),
                        network=configs.one_of(*library.NETWORKS),
                        concepts=configs.one_of(*library.CONCEPT_SOURCES))

    def __post_init__(self):
        configs.check_fields(self)

    def apply(self, environment):
        """`environment` (the concept's task, loaded) drawing `share` of its starts from the network."""
        if environment.task.definition.name != self.concept:
            raise ValueError(f'hand-offs of {self.concept!r} cannot start the task of '
                             f'{environment.task.definition.name!r}')
        task = environment.task
        task.set_start_state(HandoffStarts(self, task.start_state))
        return environment


class HandoffStarts:
    """A task's start drawer: the network's hand-off for `share` of the resets, the task's own start
    (`parametric`) for the rest.

    The network's environment is seeded from the task's random state at each hand-off, and every
    concept and selector in it acts deterministically, so a start is a function of the task's random
    state alone: a resumed run draws the starts it would have.
    """

    def __init__(self, handoffs: NetworkHandoffs, parametric):
        self.handoffs = handoffs
        self._parametric = parametric
        self._loop = None  # Built at the first hand-off, in the process that steps the task.
        self.network_steps = 0  # Environment steps the network took before its hand-offs.
        self.episodes_without_start = 0  # Network episodes that ended before the concept started.
        self.steps_before_start = 0  # The network's steps before the current episode's start (0: the task's own).

    def __call__(self, physics, world, poser, random_state):
        self.steps_before_start = 0
        if self.handoffs.share < 1.0 and random_state.uniform() >= self.handoffs.share:
            self._parametric(physics, world, poser, random_state)
            return
        recorded_starts.restore_state(physics, self.draw(random_state))

    def draw(self, random_state):
        """The physics state (qpos, qvel, act) at the network's next start of the concept."""
        loop = self._network_loop()
        for _ in range(MAX_TRIES):
            loop.environment.random_state.seed(random_state.randint(2 ** 31))
            loop.reset()
            start_steps = loop.env_steps
            ended = loop.advance(until_started=self.handoffs.concept)
            self.network_steps += loop.env_steps - start_steps
            if ended == 'started':
                self.steps_before_start = loop.env_steps - start_steps
                return recorded_starts.physics_state(loop.environment.physics)
            self.episodes_without_start += 1
        raise RuntimeError(f'the {self.handoffs.network} network did not start {self.handoffs.concept!r} in '
                           f'{MAX_TRIES} episodes in a row: its concepts before it fail')

    def _network_loop(self) -> hierarchy.HierarchicalLoop:
        if self._loop is None:
            self._loop = network_loop(self.handoffs)
        return self._loop


# The networks built in this process, by what they are made of: see `network_loop`.
_LOOPS = {}


def network_loop(handoffs: NetworkHandoffs) -> hierarchy.HierarchicalLoop:
    """The loop of `handoffs`' network, built once per process for the same network, concepts and
    weights (by their digests, so that weights replaced in the same folder build anew).

    A training run's evaluations each load a task with hand-offs; building its network would load
    the frozen concepts' checkpoints every time. Sharing one loop changes no start: every draw seeds
    the network's environment and resets it first.
    """
    weights_dir = handoffs.weights_dir or learned.WEIGHTS_DIR
    digests = tuple(sorted(learned.weights_digests(weights_dir).items()))
    key = (handoffs.network, handoffs.concepts, weights_dir, digests)
    if key not in _LOOPS:
        _LOOPS[key] = new_network_loop(handoffs)
    return _LOOPS[key]


def new_network_loop(handoffs: NetworkHandoffs) -> hierarchy.HierarchicalLoop:
    """A loop of `handoffs`' network on the full task of its own, shared with nothing."""
    network = library.build(handoffs.network, handoffs.concepts, weights_dir=handoffs.weights_dir)
    return hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=0), keep_trace=False)
