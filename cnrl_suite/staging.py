"""The Staging-1 and Staging-2 concept definitions: IK concepts have validity regions and limits too.

Staging-1 brings the open hand above the prism; Staging-2 carries the lifted prism above the cube.
"""

import collections
import dataclasses

import numpy as np

from tasks import grasp_and_stack
from tasks import lift as lift_module
from tasks import stack as stack_module
from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import world as world_module


def reached(world, point, tolerance) -> bool:
    """Whether the pinch point is within `tolerance` metres of `point`."""
    return geometry.distance(world.pinch_pos, point) < tolerance


@dataclasses.dataclass(frozen=True)
class StagingConfig:
    step_limit: int = constants.SUBTASK_STEP_LIMIT
    tolerance: float = 0.015  # Success radius, inside the next concept's 2 cm start area, in metres.
    tip_limit: float = 15.0  # Degrees.
    hand_distance_max: float = 0.1  # Staging-2: pinch point to prism beyond which the prism is lost.
    finger_close_command: float = stack_module.StackConfig().finger_close_command

    FIELD_BOUNDS = dict(
        step_limit=configs.COUNT, tolerance=configs.POSITIVE, tip_limit=configs.DEGREES,
        hand_distance_max=configs.POSITIVE, finger_close_command=configs.FINGER_COMMAND)

    def __post_init__(self):
        configs.check_fields(self)


class Staging1Concept(concept.ConceptDefinition):
    """Brings the open hand, pointing down, to the working area above the prism (where Orient starts)."""

    name = 'staging_1'
    controlled_joints = concept.ARM_JOINTS

    def __init__(self, config: StagingConfig = StagingConfig()):
        super().__init__(config)
        self._full = grasp_and_stack.GraspAndStackConcept()

    def hard_coded_velocities(self):
        velocities = np.zeros(constants.NUM_JOINTS)
        velocities[constants.NUM_ARM_JOINTS:] = -constants.FINGER_VELOCITY_LIMIT
        return velocities

    def target(self, world):
        return self._full.staging_1_point(world)

    def feature_sizes(self):
        return collections.OrderedDict(pinch_to_target=3)

    def features(self, world, context):
        return collections.OrderedDict(pinch_to_target=self.target(world) - world.pinch_pos)

    def reward(self, world, context, t):
        return 0.0

    def reward_bounds(self):
        return 0.0, 0.0

    def succeeded(self, world, context):
        return reached(world, self.target(world), self.config.tolerance)

    def failure(self, world, context):
        if geometry.tilt_degrees(world.prism_xmat) > self.config.tip_limit:
            return concept.Outcome.PRISM_TIPPED
        if world.prism_pos[2] - constants.PRISM_HALF_SIZE[2] > 0.01:
            return concept.Outcome.PRISM_OFF_TABLE  # Staging-1 is for a prism resting on the table.
        return None

    def measure(self, outcome, world, context):
        if outcome is concept.Outcome.PRISM_TIPPED:
            return (concept.tilt(world, self.config.tip_limit),)
        if outcome is concept.Outcome.PRISM_OFF_TABLE:
            return (concept.Measurement('prism above the table', float(world.prism_pos[2] - constants.PRISM_HALF_SIZE[2]),
                                        '>', 0.01, 'm'),)
        return ()


class Staging2Concept(concept.ConceptDefinition):
    """Carries the held prism to the working area above the cube (where Stack starts)."""

    name = 'staging_2'
    controlled_joints = concept.ARM_JOINTS

    def __init__(self, config: StagingConfig = StagingConfig()):
        super().__init__(config)
        self._full = grasp_and_stack.GraspAndStackConcept()
        self._lift = lift_module.LiftConcept()

    def hard_coded_velocities(self):
        velocities = np.zeros(constants.NUM_JOINTS)
        velocities[constants.NUM_ARM_JOINTS:] = self.config.finger_close_command
        return velocities

    def target(self, world):
        """Where the prism's bottom goes: the Staging-2 point above the cube."""
        return self._full.staging_2_point(world)

    def feature_sizes(self):
        return collections.OrderedDict(prism_to_target=3)

    def features(self, world, context):
        return collections.OrderedDict(prism_to_target=self.target(world) - world.prism_bottom_pos)

    def reward(self, world, context, t):
        return 0.0

    def reward_bounds(self):
        return 0.0, 0.0

    def succeeded(self, world, context):
        return geometry.distance(world.prism_bottom_pos, self.target(world)) < self.config.tolerance

    def failure(self, world, context):
        if world.contacts[world_module.CONTACT_PRISM_TABLE]:
            return concept.Outcome.PRISM_TOUCHED_TABLE
        if geometry.distance(world.pinch_pos, world.prism_pos) > self.config.hand_distance_max:
            return concept.Outcome.HAND_TOO_FAR
        return None

    def measure(self, outcome, world, context):
        if outcome is concept.Outcome.PRISM_TOUCHED_TABLE:
            return (concept.Measurement('prism-table contacts', float(world.contacts[world_module.CONTACT_PRISM_TABLE]),
                                        '>', 0),)
        if outcome is concept.Outcome.HAND_TOO_FAR:
            return (concept.hand_distance(world, self.config.hand_distance_max),)
        return ()

    def can_start(self, world):
        return self._lift.succeeded(world, {}) and super().can_start(world)
