"""One definition of a control concept, shared by its training task and by concept networks.

A `ConceptDefinition` says what a concept sees (its Table 1 state features, from a `WorldState`), what its
action means (its Table 2 action, mapped to the nine joint velocities with the hard-coded parts added),
how it is rewarded (Appendix A), when it ends (Appendix B) and where it may run (its validity region).
The task in `tasks/` and the concept network in `cnrl_suite/` call the same methods, so a concept trained
in its task is valid in a network without glue code.
"""

import abc
import collections
import dataclasses
import enum
import operator
from typing import Any, Mapping, Optional, Tuple

from dm_env import specs
import numpy as np

from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import world as world_module


class Outcome(str, enum.Enum):
    """How an episode (or one run of a concept) ended."""
    SUCCESS = 'success'
    TIME_LIMIT = 'time_limit'
    HAND_TOO_FAR = 'hand_too_far'  # Orient, Lift: the pinch point left the region around the prism.
    PRISM_TIPPED = 'prism_tipped'  # Orient (Lift optionally; Grasp's region): the prism tipped past the limit.
    TURNED_AWAY = 'turned_away'  # Orient: the finger line turned further off than at its start.
    # Orient (Stack optionally): came down near the prism (Orient) or the cube (Stack) not yet lined up.
    DESCENDED_MISALIGNED = 'descended_misaligned'
    PRISM_LEFT_CYLINDER = 'prism_left_cylinder'  # Lift: the prism slid outside the lift cylinder.
    GRASP_MISSED = 'grasp_missed'  # Lift: the fingers closed without pinching the prism.
    HAND_TOO_LOW = 'hand_too_low'  # Lift, optionally: the open hand pushed down below the prism.
    PRISM_TOO_FAR_FROM_CUBE = 'prism_too_far_from_cube'  # Stack.
    PRISM_TOUCHED_TABLE = 'prism_touched_table'  # Stack: the prism touched the ground.
    STALLED = 'stalled'  # Stack in a network with Restack: the prism set down on the cube and left there.
    PRISM_OFF_TABLE = 'prism_off_table'  # Grasp-and-Stack: the prism left the workspace.
    # Concept networks: a selector with no child valid here, and a child chosen outside its region
    # (the paper's no-op variant).
    NO_VALID_CHILD = 'no_valid_child'
    CHOSEN_OUTSIDE_REGION = 'chosen_outside_region'

    @property
    def is_failure(self) -> bool:
        return self not in (Outcome.SUCCESS, Outcome.TIME_LIMIT)


_RELATIONS = {'>': operator.gt, '<': operator.lt, '>=': operator.ge}


@dataclasses.dataclass(frozen=True)
class Measurement:
    """A measured quantity against the limit it crossed: why a run ended, in numbers a person can check.

    `str` gives e.g. "tilt 17.2 degrees > 15 degrees".
    """
    quantity: str
    value: float
    relation: str  # One of '>', '<', '>='.
    limit: float
    unit: str = ''

    def __post_init__(self):
        if self.relation not in _RELATIONS:
            raise ValueError(f'`relation` must be one of {sorted(_RELATIONS)}, got {self.relation!r}')

    @property
    def holds(self) -> bool:
        """Whether the value is across the limit (so that this measurement explains an end)."""
        return _RELATIONS[self.relation](float(self.value), float(self.limit))

    def __str__(self):
        unit = f' {self.unit}' if self.unit else ''
        return f'{self.quantity} {self.value:.3g}{unit} {self.relation} {self.limit:.3g}{unit}'


def explain(outcome: 'Outcome', measurements: Tuple[Measurement, ...] = ()) -> str:
    """An outcome in words with the measurements behind it: "prism_tipped: tilt 17.2 degrees > 15 degrees"."""
    if not measurements:
        return outcome.value
    return f'{outcome.value}: ' + ' and '.join(str(m) for m in measurements)


def tilt(world, limit: float) -> Measurement:
    """The prism's tilt from upright against `limit`, in degrees."""
    return Measurement('tilt', geometry.tilt_degrees(world.prism_xmat), '>', limit, 'degrees')


def hand_distance(world, limit: float) -> Measurement:
    """The pinch point's distance from the prism's centre against `limit`, in metres."""
    return Measurement('hand-prism distance', geometry.distance(world.pinch_pos, world.prism_pos), '>',
                       limit, 'm')


ARM_JOINTS = tuple(range(constants.NUM_ARM_JOINTS))
_JOINT_LIMITS = np.concatenate([constants.ARM_VELOCITY_LIMITS,
                                np.full(constants.NUM_FINGERS, constants.FINGER_VELOCITY_LIMIT)])
_JOINT_NAMES = tuple(f'joint_{i}' for i in range(1, 7)) + ('finger_1', 'finger_2', 'finger_3')


def joint_sin_cos(joint_pos: np.ndarray) -> np.ndarray:
    """Sines then cosines of joint angles: continuous across the unlimited joints' wrap."""
    return np.concatenate([np.sin(joint_pos), np.cos(joint_pos)])


def finger_line_yaw_pitch(world, axes: tuple, frame_xmat=None) -> np.ndarray:
    """The finger line's signed yaw and pitch against the nearest allowed axis of the prism (or of the
    frame `frame_xmat`, the cube's for Stack), degrees / 90."""
    xmat = world.prism_xmat if frame_xmat is None else frame_xmat
    return geometry.signed_line_orientation(geometry.finger_line(world.pinch_xmat), xmat, axes) / 90.0


class LatestWorldValue:
    """`compute(world)` for the latest world state asked about, kept until another state is asked.

    Features, reward and terminals each ask about the same state in turn, and every control step makes
    a new `WorldState`; states hold arrays and do not hash, so identity, not `functools.lru_cache`,
    tells them apart.
    """

    def __init__(self, compute):
        self._compute = compute
        self._world, self._value = None, None

    def __call__(self, world):
        if world is not self._world:
            self._world, self._value = world, self._compute(world)
        return self._value


def step_decay(t: int, step_limit: int) -> float:
    """The appendix's time decay gamma_t = 1 - t / t_max, with t the 0-based index of the step."""
    return 1.0 - t / step_limit


class ConceptDefinition(abc.ABC):
    """A control concept's state, action, reward, terminals and validity, given its frozen config.

    Subclasses set `name`, `controlled_joints` (indices into the nine joints that the policy commands)
    and implement the abstract methods. `context` is what a concept remembers from the state in which it
    was activated (Lift's prism start position); `t` is the 0-based index of the concept's current step.
    """

    name: str = ''
    controlled_joints: tuple = ()

    def __init__(self, config):
        self.config = config
        self._controlled_index = np.array(self.controlled_joints, dtype=np.int64)

    @property
    def step_limit(self) -> int:
        return self.config.step_limit

    # Actions.
    def action_spec(self) -> specs.BoundedArray:
        limits = _JOINT_LIMITS[list(self.controlled_joints)]
        names = '\t'.join(_JOINT_NAMES[i] for i in self.controlled_joints)
        return specs.BoundedArray(shape=(len(self.controlled_joints),), dtype=np.float64,
                                  minimum=-limits, maximum=limits, name=names)

    def joint_velocities(self, action: np.ndarray) -> np.ndarray:
        """The nine target joint velocities: the policy's action plus the concept's hard-coded parts."""
        velocities = self.hard_coded_velocities()
        velocities[self._controlled_index] = action
        return velocities


    @abc.abstractmethod
    def hard_coded_velocities(self) -> np.ndarray:
        """Nine velocities for the joints the policy does not command (entries it commands are ignored)."""

    # State.
    def begin(self, world: world_module.WorldState) -> Mapping[str, Any]:
        """What the concept remembers from the state it starts in. Default: nothing."""
        del world  # Unused.
        return {}

    @abc.abstractmethod
    def features(self, world: world_module.WorldState, context) -> 'collections.OrderedDict[str, np.ndarray]':
        """The concept's Table 1 state, as named float arrays in a fixed order."""

    def state(self, world: world_module.WorldState, context) -> np.ndarray:
        """The concept's state as one flat vector (its features concatenated in order)."""
        return np.concatenate(list(self.features(world, context).values()))

    def feature_specs(self) -> 'collections.OrderedDict[str, specs.Array]':
        return collections.OrderedDict(
            (name, specs.Array(shape=(size,), dtype=np.float64, name=name))
            for name, size in self.feature_sizes().items())

    @abc.abstractmethod
    def feature_sizes(self) -> 'collections.OrderedDict[str, int]':
        """The size of each feature, in the order `features` returns them."""

    # Reward, terminals, validity.
    @abc.abstractmethod
    def reward(self, world: world_module.WorldState, context, t: int) -> float:
        """Appendix A's shaped reward for the step with 0-based index `t`."""

    @abc.abstractmethod
    def reward_bounds(self) -> tuple:
        """(lowest, highest) reward a step can earn."""

    @abc.abstractmethod
    def succeeded(self, world: world_module.WorldState, context) -> bool:
        """The concept's goal (Appendix B's success terminal)."""

    @abc.abstractmethod
    def failure(self, world: world_module.WorldState, context) -> Optional[Outcome]:
        """The failure terminal that holds, if any: the state has left the concept's validity region."""

    def measure(self, outcome: Outcome, world: world_module.WorldState, context) -> Tuple[Measurement, ...]:
        """The measurements behind failure terminal `outcome` in `world`: each holds when `failure`
        returns `outcome`. Empty for an outcome the definition does not measure."""
        del outcome, world, context  # A definition with failure terminals measures them.
        return ()

    def can_start(self, world: world_module.WorldState) -> bool:
        """Whether the concept may be activated in `world` (its validity region for starting)."""
        context = self.begin(world)
        return self.failure(world, context) is None and not self.succeeded(world, context)

    def outcome(self, world: world_module.WorldState, context, steps_taken: int) -> Optional[Outcome]:
        """How the concept's run ends after `steps_taken` steps, or None while it goes on."""
        if self.succeeded(world, context):
            return Outcome.SUCCESS
        failure = self.failure(world, context)
        if failure is not None:
            return failure
        if steps_taken >= self.step_limit:
            return Outcome.TIME_LIMIT
        return None


def check_bonus(name: str, bonus: float, best_shaped_reward: float, step_limit: int):
    """Raises unless `bonus` beats staying in the best shaped state for the rest of the episode.

    With gamma_t = 1 - t/T, succeeding at step t earns gamma_t * bonus while staying earns
    sum_{k>=t} gamma_k * best = gamma_t * best * (T - t + 1) / 2, which is largest at t = 0.
    """
    bound = best_shaped_reward * (step_limit + 1) / 2
    if not bonus > bound:
        raise ValueError(f'`{name}` = {bonus} must exceed {bound}, what staying in the best shaped state '
                         f'for the rest of a {step_limit}-step episode earns')
