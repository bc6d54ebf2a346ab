"""Grasp-and-Stack: the full task, grasp the prism and stack it on the cube, in 150 steps.

Its reward is Appendix A's staged full-task reward, which the selectors of a concept network maximize;
its observation is Table 1's selector features plus full proprioception plus the whole `WorldState` as one flat `world_state` vector,
so a concept network can compute each child concept's own state from it.
"""

import collections
import dataclasses
from typing import Tuple

import numpy as np

from tasks import lift
from tasks import orient
from tasks import stack
from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import initializers


@dataclasses.dataclass(frozen=True)
class GraspAndStackConfig:
    """Every constant of the full task. The paper names the weights but gives no values: ours are choices.

    The appendix lists w_stage2 under the same condition as w_stack, a typo: here stage 2 holds when the
    prism is lifted and its bottom is within `stage_tolerance` of the Staging-2 point above the cube.
    Stage rewards are paid on every step the stage holds, so w_stack exceeds step_limit * w_stage2: ending
    the episode stacked is worth more than lingering at any earlier stage.
    """
    step_limit: int = constants.FULL_TASK_STEP_LIMIT  # Paper: 150 steps.
    w_stage1: float = 0.01  # Pinch point at the Staging-1 point above the prism.
    w_grasp: float = 0.02  # Prism lifted (Lift's success).
    w_stage2: float = 0.03  # Prism lifted and at the Staging-2 point above the cube.
    w_stack: float = 10.0  # Stacked (Stack's success); ends the episode.
    stage1_height: float = orient.OrientConfig().start_height  # Staging-1 point above the prism centre.
    stage2_height: float = stack.StackConfig().start_height  # Staging-2 point: prism bottom above cube top.
    # Radius of the staging points' working areas, in metres: Orient and Stack start within 2 cm of them,
    # and 5 mm more lets the arm settle.
    stage_tolerance: float = 0.025
    workspace_radius: float = 0.35  # Prism xy distance from the arm's workspace centre that fails it.
    start_pinch_pos: Tuple[float, float, float] = (0.0, 0.15, 0.25)  # Centre of the pinch point's start area, in metres.
    start_range: float = 0.05  # Half-width of the start area in x, y and z, in metres. Choice.

    FIELD_BOUNDS = dict(
        step_limit=configs.COUNT, w_stage1=configs.NON_NEGATIVE, w_grasp=configs.NON_NEGATIVE,
        w_stage2=configs.NON_NEGATIVE, w_stack=configs.POSITIVE, stage1_height=configs.POSITIVE,
        stage2_height=configs.POSITIVE, stage_tolerance=configs.POSITIVE, workspace_radius=configs.POSITIVE,
        start_pinch_pos=configs.ANY_FINITE, start_range=configs.NON_NEGATIVE)

    def __post_init__(self):
        configs.check_fields(self)
        if not self.w_stage1 < self.w_grasp < self.w_stage2 < self.w_stack:
            raise ValueError('stage weights must increase: w_stage1 < w_grasp < w_stage2 < w_stack')
        if not self.w_stack > self.step_limit * self.w_stage2:
            raise ValueError(f'`w_stack` = {self.w_stack} must exceed step_limit * w_stage2 = '
                             f'{self.step_limit * self.w_stage2}, what lingering at stage 2 earns')


SELECTOR_FEATURES = ('pinch_pos', 'pinch_to_prism_distance', 'prism_pos', 'cube_pos',
                     'prism_to_cube_distance')
_WORKSPACE_CENTRE_XY = (constants.PRISM_NOMINAL_XY + constants.CUBE_NOMINAL_XY) / 2


class GraspAndStackConcept(concept.ConceptDefinition):
    """The full task as a concept: the root of a concept network, commanding all nine joints."""

    name = 'grasp_and_stack'
    controlled_joints = tuple(range(constants.NUM_JOINTS))

    def __init__(self, config: GraspAndStackConfig = GraspAndStackConfig()):
        super().__init__(config)
        self.lift = lift.LiftConcept()
        self.stack = stack.StackConcept()
        self._stage = concept.LatestWorldValue(self._compute_stage)

    def hard_coded_velocities(self):
        return np.zeros(constants.NUM_JOINTS)

    def feature_sizes(self):
        return collections.OrderedDict(pinch_pos=3, pinch_to_prism_distance=1, prism_pos=3, cube_pos=3,
                                       prism_to_cube_distance=1, joint_sin_cos=18, joint_vel=9)

    def features(self, world, context):
        del context  # Unused.
        return collections.OrderedDict(
            pinch_pos=world.pinch_pos,
            pinch_to_prism_distance=np.array([geometry.distance(world.pinch_pos, world.prism_pos)]),
            prism_pos=world.prism_pos,
            cube_pos=world.cube_pos,
            prism_to_cube_distance=np.array([geometry.distance(world.prism_bottom_pos,
                                                               world.cube_top_pos)]),
            joint_sin_cos=concept.joint_sin_cos(world.joint_pos),
            joint_vel=world.joint_vel)

    def staging_1_point(self, world):
        return world.prism_pos + np.array([0., 0., self.config.stage1_height])

    def staging_2_point(self, world):
        """Where the prism's bottom is held above the cube before Stack."""
        return world.cube_top_pos + np.array([0., 0., self.config.stage2_height])

    def stage(self, world) -> int:
        """The highest stage the state is in: 0 none, 1 staged above the prism, 2 grasped, 3 staged above
        the cube, 4 stacked. Reward and terminals both ask, so the latest answer is kept."""
        return self._stage(world)

    def _compute_stage(self, world) -> int:
        if self.stack.succeeded(world, {}):
            return 4
        lifted = self.lift.succeeded(world, {})
        tolerance = self.config.stage_tolerance
        if lifted and geometry.distance(world.prism_bottom_pos, self.staging_2_point(world)) < tolerance:
            return 3
        if lifted:
            return 2
        if geometry.distance(world.pinch_pos, self.staging_1_point(world)) < tolerance:
            return 1
        return 0

    def reward(self, world, context, t):
        del context, t  # Unused: the full task's reward has no time decay.
        c = self.config
        return (0.0, c.w_stage1, c.w_grasp, c.w_stage2, c.w_stack)[self.stage(world)]

    def reward_bounds(self):
        return 0.0, self.config.w_stack

    def succeeded(self, world, context):
        del context  # Unused.
        return self.stage(world) == 4

    def failure(self, world, context):
        del context  # Unused.
        off_centre = world.prism_pos[:2] - _WORKSPACE_CENTRE_XY
        if np.sqrt(off_centre @ off_centre) > self.config.workspace_radius or world.prism_pos[2] < -0.05:
            return concept.Outcome.PRISM_OFF_TABLE
        return None

    def measure(self, outcome, world, context):
        del context  # Unused.
        if outcome is not concept.Outcome.PRISM_OFF_TABLE:
            return ()
        off_centre = world.prism_pos[:2] - _WORKSPACE_CENTRE_XY
        radius = concept.Measurement('prism off the workspace centre', float(np.sqrt(off_centre @ off_centre)),
                                     '>', self.config.workspace_radius, 'm')
        height = concept.Measurement('prism height', float(world.prism_pos[2]), '<', -0.05, 'm')
        return tuple(m for m in (radius, height) if m.holds)


def start_state(config: GraspAndStackConfig):
    """Props on the table, the open hand somewhere in the start area above the workspace."""
    definition = GraspAndStackConcept(config)

    def initialize(physics, world, poser, random_state):
        prism, cube = initializers.sample_prop_poses(random_state)
        initializers.place_props_on_table(physics, world, prism, cube)
        target = np.asarray(config.start_pinch_pos) + random_state.uniform(-1, 1, 3) * config.start_range
        initializers.place_hand(physics, world, poser, random_state, target, 0.0,
                                constants.FINGERS_OPEN_QPOS, definition.hard_coded_velocities(),
                                joint_noise=True)

    return initialize
