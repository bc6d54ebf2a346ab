"""Ways back for the network: Release, when the prism tips in the closing hand or the hand closes
beside it, and Restack, when Stack sets the prism down on the cube a little off.

Orient and Lift end with Grasp's `prism_tipped` when the prism leans past 15 degrees in the fingers, and
then no child of the root may start: Staging-1 and Grasp need the prism upright, Staging-2 and Stack
need it lifted. A prism that leans on its bottom edge stands again once the hand lets go, so Release
opens the fingers, waits for them to clear, and raises the hand; Staging-1 or Grasp may then start
again. It is a classical concept like the staging ones, with its own region: it may start only where
the prism is tipped past Grasp's limit, not lifted, and near the hand. (The fingers may already have
lost it as it tipped, so Release does not ask that they touch it; a prism dropped on the way to the
cube may start it too, and where that prism falls over, the failure stays the dropping concept's:
`evaluation.failure_cause`.)

Where Lift's fingers close on nothing beside a standing prism (its missed grasp), Grasp would choose
Orient and Lift again over closed fingers and fail; Release may start there too, opening the hand and
raising it, and in the two-level network Grasp ends there (`GraspEndingForRelease`) so that the root
can choose it.

Stack sometimes sets the prism down on the cube about a centimetre off the top's centre, or turned past
its 10 degrees, and neither slides nor turns it the rest of the way: it runs out its steps, and too few
of the episode's are left to carry the prism back and stack again. With Restack in the network, a
learned Stack ends (`stalled`) once the prism has rested on the cube unstacked for a few steps
(`StackEndingForRestack`), and Restack, a classical concept, lifts the prism 2 cm, centres it over the
cube with the finger line at the cube's nearest face and sets it down again
(`scripted.RestackController`).
"""

import collections
import dataclasses
from typing import Optional

import numpy as np

from cnrl_suite import kinematics
from cnrl_suite import staging
from tasks import grasp as grasp_module
from tasks import lift as lift_module
from tasks import stack as stack_module
from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import world as world_module


@dataclasses.dataclass(frozen=True)
class ReleaseConfig:
    step_limit: int = 12  # Choice: room for the fingers to open and the hand to rise.
    rise: float = 0.06  # How far the open hand rises above where Release began, metres. Choice.
    open_steps: int = 4  # Steps the arm holds still while the fingers open, before it rises. Choice.
    start_tilt: float = grasp_module.GraspConfig().tip_limit  # Release starts past Grasp's tip limit.
    fallen_tilt: float = 80.0  # Degrees: a prism tipped further lies on its side; Release cannot help.
    upright_tilt: float = 5.0  # Degrees: success needs the prism standing within this of upright.
    hand_distance_max: float = 0.15  # Pinch point to prism beyond which the prism is not in the hand, m.
    # Release may also start where the opposed fingertips are closer than this, metres, without pinching
    # the prism: Lift's missed grasp (Lift's own `missed_grasp_pinch`), the hand closed beside a standing
    # prism, from which Orient cannot grasp it. None: only over a tipped prism.
    missed_grasp_pinch: Optional[float] = lift_module.LiftConfig().missed_grasp_pinch

    FIELD_BOUNDS = dict(step_limit=configs.COUNT, rise=configs.POSITIVE, open_steps=configs.NON_NEGATIVE,
                        start_tilt=configs.DEGREES, fallen_tilt=configs.DEGREES, upright_tilt=configs.DEGREES,
                        hand_distance_max=configs.POSITIVE, missed_grasp_pinch=configs.POSITIVE)

    def __post_init__(self):
        configs.check_fields(self)
        if not self.upright_tilt < self.start_tilt < self.fallen_tilt:
            raise ValueError(f'ReleaseConfig needs upright_tilt < start_tilt < fallen_tilt, got '
                             f'{self.upright_tilt}, {self.start_tilt} and {self.fallen_tilt}')


class ReleaseConcept(concept.ConceptDefinition):
    """Opens the hand over a prism tipped in it or beside it after a missed grasp, and raises the hand;
    succeeds once the prism stands clear of it."""

    name = 'release'
    controlled_joints = concept.ARM_JOINTS

    def __init__(self, config: ReleaseConfig = ReleaseConfig()):
        super().__init__(config)
        self._lift = lift_module.LiftConcept()

    def hard_coded_velocities(self):
        velocities = np.zeros(constants.NUM_JOINTS)
        velocities[constants.NUM_ARM_JOINTS:] = -constants.FINGER_VELOCITY_LIMIT
        return velocities

    def begin(self, world):
        return {'pinch_start_height': float(world.pinch_pos[2])}

    def feature_sizes(self):
        return collections.OrderedDict(prism_tilt=1)

    def features(self, world, context):
        return collections.OrderedDict(prism_tilt=np.array([geometry.tilt_degrees(world.prism_xmat)]))

    def reward(self, world, context, t):
        return 0.0

    def reward_bounds(self):
        return 0.0, 0.0

    def risen(self, world, context) -> bool:
        """Whether the hand is up most of `rise` from where Release began."""
        return world.pinch_pos[2] - context['pinch_start_height'] > 0.75 * self.config.rise

    def succeeded(self, world, context):
        return (geometry.tilt_degrees(world.prism_xmat) < self.config.upright_tilt
                and not world.contacts[world_module.CONTACT_PRISM_HAND] and self.risen(world, context))

    def failure(self, world, context):
        if geometry.tilt_degrees(world.prism_xmat) > self.config.fallen_tilt:
            return concept.Outcome.PRISM_TIPPED
        if geometry.distance(world.pinch_pos, world.prism_pos) > self.config.hand_distance_max:
            return concept.Outcome.HAND_TOO_FAR
        return None

    def measure(self, outcome, world, context):
        if outcome is concept.Outcome.PRISM_TIPPED:
            return (concept.tilt(world, self.config.fallen_tilt),)
        if outcome is concept.Outcome.HAND_TOO_FAR:
            return (concept.hand_distance(world, self.config.hand_distance_max),)
        return ()

    def missed_grasp(self, world) -> bool:
        """Whether the fingers closed beside the prism without pinching it (with `missed_grasp_pinch`)."""
        gap = self.config.missed_grasp_pinch
        return gap is not None and self._lift.closed_on_air(world, gap)

    def missed_grasp_measurement(self, world) -> concept.Measurement:
        """The fingertip gap that `missed_grasp` judged, for the ending of the concept that missed."""
        return self._lift.fingertip_gap(world, self.config.missed_grasp_pinch)

    def can_start(self, world):
        tipped = geometry.tilt_degrees(world.prism_xmat) > self.config.start_tilt
        return ((tipped or self.missed_grasp(world))
                and not self._lift.succeeded(world, {}) and super().can_start(world))


class GraspEndingForRelease(grasp_module.GraspConcept):
    """Grasp that also ends, failed, where Release may start after a missed grasp, so that its selector
    hands the root the choice of Release; plain Grasp would choose Orient or Lift again over closed
    fingers."""

    def __init__(self, release: ReleaseConcept, config: grasp_module.GraspConfig = grasp_module.GraspConfig()):
        super().__init__(config)
        self._release = release

    def failure(self, world, context):
        failure = super().failure(world, context)
        if failure is None and self._release.missed_grasp(world):
            return concept.Outcome.GRASP_MISSED
        return failure

    def measure(self, outcome, world, context):
        if outcome is concept.Outcome.GRASP_MISSED:
            return (self._release.missed_grasp_measurement(world),)
        return super().measure(outcome, world, context)


class ReleaseController:
    """Holds the arm while the fingers open, then servos the pinch point `rise` straight up."""

    def __init__(self, config: ReleaseConfig = ReleaseConfig()):
        self._config = config
        self._steps = 0
        self._target = None

    def reset(self, world):
        self._steps = 0
        above = world.pinch_pos + np.array([0., 0., self._config.rise])
        self._target = kinematics.shared_kinematics().solve(world, above, yaw=kinematics.pinch_yaw(world))

    def __call__(self, world):
        self._steps += 1
        if self._steps <= self._config.open_steps:
            return np.zeros(constants.NUM_ARM_JOINTS)
        return kinematics.servo(self._target, world.joint_pos)


@dataclasses.dataclass(frozen=True)
class RestackConfig:
    step_limit: int = 40  # Choice: room to rise, centre and lower the prism, and to lower it again once.
    # Steps the prism rests on the cube unstacked, Restack free to start, before Stack ends. Choice.
    stall_steps: int = 6
    rise: float = 0.02  # How far Restack lifts the prism off the cube before centring it, metres. Choice.
    hand_distance_max: float = staging.StagingConfig().hand_distance_max  # Staging-2's: the prism is lost.
    finger_close_command: float = stack_module.StackConfig().finger_close_command  # Stack's grip.

    FIELD_BOUNDS = dict(
        step_limit=configs.COUNT, stall_steps=configs.COUNT, rise=configs.POSITIVE,
        hand_distance_max=configs.POSITIVE, finger_close_command=configs.FINGER_COMMAND)

    def __post_init__(self):
        configs.check_fields(self)


class RestackConcept(concept.ConceptDefinition):
    """Lifts a held prism that rests on the cube unstacked, centres it over the cube and sets it down
    again; succeeds where Stack does."""

    name = 'restack'
    controlled_joints = concept.ARM_JOINTS

    def __init__(self, config: RestackConfig = RestackConfig()):
        super().__init__(config)
        self._stack = stack_module.StackConcept()
        self._carry = staging.Staging2Concept(staging.StagingConfig(hand_distance_max=config.hand_distance_max))

    def hard_coded_velocities(self):
        velocities = np.zeros(constants.NUM_JOINTS)
        velocities[constants.NUM_ARM_JOINTS:] = self.config.finger_close_command
        return velocities

    def feature_sizes(self):
        return collections.OrderedDict(prism_to_cube_top=3)

    def features(self, world, context):
        return collections.OrderedDict(prism_to_cube_top=world.cube_top_pos - world.prism_bottom_pos)

    def reward(self, world, context, t):
        return 0.0

    def reward_bounds(self):
        return 0.0, 0.0

    def succeeded(self, world, context):
        return self._stack.succeeded(world, context)

    def failure(self, world, context):
        return self._carry.failure(world, context)  # Staging-2's: the prism on the table, or out of the hand.

    def measure(self, outcome, world, context):
        return self._carry.measure(outcome, world, context)

    def can_start(self, world):
        """Where the prism rests on the cube pinched between the opposed fingers, in the region and not
        stacked (`ConceptDefinition.can_start`)."""
        contacts = world.contacts
        return bool(contacts[world_module.CONTACT_PRISM_CUBE] and contacts[world_module.CONTACT_PRISM_THUMB]
                    and contacts[world_module.CONTACT_PRISM_FINGER_3]) and super().can_start(world)


class StackEndingForRestack(stack_module.StackConcept):
    """Stack that also ends, failed (`stalled`), once the prism has rested on the cube for Restack's
    `stall_steps` steps in a row unstacked, where Restack may start, so that the root can choose it."""

    def __init__(self, config: stack_module.StackConfig = stack_module.StackConfig(),
                 restack: RestackConcept = RestackConcept()):
        super().__init__(config)
        self._restack = restack

    def begin(self, world):
        context = dict(super().begin(world))
        context['resting_steps'] = 0
        return context

    def failure(self, world, context):
        """Stack's failures, then the stall: asked once a step, it counts the steps resting on the cube."""
        failure = super().failure(world, context)
        if failure is not None or 'resting_steps' not in context:
            return failure
        resting = world.contacts[world_module.CONTACT_PRISM_CUBE] > 0
        context['resting_steps'] = context['resting_steps'] + 1 if resting else 0
        if context['resting_steps'] >= self._restack.config.stall_steps and self._restack.can_start(world):
            return concept.Outcome.STALLED
        return None

    def measure(self, outcome, world, context):
        if outcome is concept.Outcome.STALLED:
            return (concept.Measurement('steps resting on the cube unstacked', float(context['resting_steps']),
                                        '>=', self._restack.config.stall_steps),)
        return super().measure(outcome, world, context)
