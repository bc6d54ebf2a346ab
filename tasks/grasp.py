"""Grasp: the selector concept over Orient and Lift in the paper's two-level network.

It has no task of its own (its children are trained in theirs); its definition gives the selector's
reward (Appendix A, R_grasp), when it has done its job (the prism is lifted: Lift's success), where it
may run, and its step limit.
"""

import collections
import dataclasses

import numpy as np

from tasks import lift
from tasks import orient
from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry


@dataclasses.dataclass(frozen=True)
class GraspConfig:
    """R_grasp = b_lift if lifted; w_theta if in Orient's success set; else 0."""
    step_limit: int = 2 * constants.SUBTASK_STEP_LIMIT  # Room for one Orient and one Lift. Choice.
    b_lift: float = 1.0  # Choice: the selector's rewards need no shaping scale, only an order.
    w_theta: float = 0.1
    hand_distance_max: float = 0.25  # Pinch point to prism beyond which Grasp's region ends. Choice.
    tip_limit: float = orient.OrientConfig().tip_limit

    FIELD_BOUNDS = dict(step_limit=configs.COUNT, b_lift=configs.POSITIVE, w_theta=configs.NON_NEGATIVE,
                        hand_distance_max=configs.POSITIVE, tip_limit=configs.DEGREES)

    def __post_init__(self):
        configs.check_fields(self)


class GraspConcept(concept.ConceptDefinition):
    """Grasp's definition: shared by the selector in a network and by anything that trains it."""

    name = 'grasp'
    controlled_joints = tuple(range(constants.NUM_JOINTS))

    def __init__(self, config: GraspConfig = GraspConfig()):
        super().__init__(config)
        self.orient = orient.OrientConcept()
        self.lift = lift.LiftConcept()

    def hard_coded_velocities(self):
        return np.zeros(constants.NUM_JOINTS)

    def feature_sizes(self):
        return collections.OrderedDict(pinch_pos=3, pinch_to_prism_distance=1, prism_pos=3,
                                       finger_line_angles=3, pinch_to_goal=3)

    def features(self, world, context):
        orient_features = self.orient.features(world, context)
        return collections.OrderedDict(
            pinch_pos=world.pinch_pos,
            pinch_to_prism_distance=np.array([geometry.distance(world.pinch_pos, world.prism_pos)]),
            prism_pos=world.prism_pos,
            finger_line_angles=orient_features['finger_line_angles'],
            pinch_to_goal=orient_features['pinch_to_goal'])

    def measure(self, outcome, world, context):
        del context  # Unused.
        if outcome is concept.Outcome.PRISM_TIPPED:
            return (concept.tilt(world, self.config.tip_limit),)
        if outcome is concept.Outcome.HAND_TOO_FAR:
            return (concept.hand_distance(world, self.config.hand_distance_max),)
        return ()

    def reward(self, world, context, t):
        del t  # Unused.
        if self.lift.succeeded(world, context):
            return self.config.b_lift
        if self.orient.succeeded(world, context):
            return self.config.w_theta
        return 0.0

    def reward_bounds(self):
        return 0.0, self.config.b_lift

    def succeeded(self, world, context):
        return self.lift.succeeded(world, context)

    def failure(self, world, context):
        del context  # Unused.
        if geometry.tilt_degrees(world.prism_xmat) > self.config.tip_limit:
            return concept.Outcome.PRISM_TIPPED
        if geometry.distance(world.pinch_pos, world.prism_pos) > self.config.hand_distance_max:
            return concept.Outcome.HAND_TOO_FAR
        return None
