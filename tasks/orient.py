"""Orient: align the open hand's opposed fingers with the prism, the pinch point 1.5 cm above it.

Starts where Staging-1 ends: the pinch point in the working area above the prism, hand pointing down.
Reward, Appendix A; terminals, Appendix B; state, Table 1; action, Table 2 (six arm joints, fingers held
open).
"""

import collections
import dataclasses
from typing import Optional, Tuple

import numpy as np

from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import initializers
from tasks.shared import shaping


@dataclasses.dataclass(frozen=True)
class OrientConfig:
    """Every constant of the Orient concept. Paper values where it gives them; our choices say so."""
    step_limit: int = constants.SUBTASK_STEP_LIMIT  # Paper: subconcepts end after 50 steps.
    pre_grasp_height: float = 0.015  # Paper: the goal is 1.5 cm above the prism's centre, in metres.
    # Prism axes the finger line may align with. Ours is 8 x 3 x 3 cm, not symmetric in x and y, so only
    # y (across the 3 cm width) gives a grasp; the paper's symmetric prism used ('x', 'y').
    grasp_axes: Tuple[str, ...] = ('y',)
    alpha_theta: float = 0.4  # Paper: sharpness of the angular shaping.
    alpha_d: float = 0.4  # Paper gives none; the same sharpness as the angle.
    w_theta: float = 0.5  # Choice: angle and distance weigh equally, best shaped reward 1.
    w_d: float = 0.5
    bonus: float = 50.0  # Choice: exceeds (step_limit + 1) / 2 = 25.5, the most that staying earns.
    distance_tolerance: float = 0.01  # eps_d, in metres. Choice.
    angle_tolerance: float = 10.0  # eps_theta, in degrees. Choice.
    # Guiding terminals (Appendix B's "too far from the prism", made tight, and two of ours; their effect
    # on training: docs/results.md). The paper's terminals: d_max=0.2, turn_away_margin=None,
    # misaligned_height=None.
    # Distance of the pinch point from the goal beyond which the episode ends, in metres: starts are at
    # most 10.5 cm away, so the hand may not back off more than a few centimetres. Choice (0.2 with the paper's terminals).
    d_max: float = 0.12
    # The episode ends once theta_xy exceeds its value at the start by more than this many degrees, so
    # that turning the wrist the long way round ends it; None turns it off. Choice.
    turn_away_margin: Optional[float] = 10.0
    # The episode ends if the pinch point comes lower than this many metres above the goal while theta_xy
    # is above misaligned_angle, where open fingers not yet turned would meet the prism (the scripted
    # Orient turns first, 4 cm above); None turns it off. Choice.
    misaligned_height: Optional[float] = 0.03
    misaligned_angle: float = 20.0  # In degrees. Choice.
    tip_limit: float = 15.0  # Paper: the episode ends if the prism tips more than 15 degrees.
    # Start: where Staging-1 ends, a working area centred start_height above the prism's centre.
    start_height: float = 0.1  # In metres. Choice.
    start_range: float = 0.02  # Radius of that working area, in metres (Staging-1's tolerance). Choice.
    start_yaw_range: float = 0.1  # Hand yaw about world z at the start, +-rad. Choice.
    start_joint_speed: float = 0.3  # Std of the arm joints' start velocities, rad/s: Staging-1 hands
    # over moving, as Staging-2 does (measured 0.5-1.3 rad/s there). Choice.
    # Choice, off by default (Table 1 as we read it): also observe the finger line's signed yaw and
    # pitch against the grasp axis, in degrees / 90. Table 1's angles are unsigned, so they do not say
    # which way to turn the wrist; a policy must work that out from the joint angles and the quaternion.
    signed_finger_line: bool = False

    FIELD_BOUNDS = dict(
        step_limit=configs.COUNT, pre_grasp_height=configs.NON_NEGATIVE, grasp_axes=configs.one_of('x', 'y', 'z'),
        alpha_theta=configs.POSITIVE, alpha_d=configs.POSITIVE, w_theta=configs.NON_NEGATIVE,
        w_d=configs.NON_NEGATIVE, bonus=configs.POSITIVE, distance_tolerance=configs.POSITIVE,
        angle_tolerance=configs.DEGREES, d_max=configs.POSITIVE, turn_away_margin=configs.DEGREES,
        misaligned_height=configs.POSITIVE, misaligned_angle=configs.DEGREES, tip_limit=configs.DEGREES,
        start_height=configs.POSITIVE, start_range=configs.NON_NEGATIVE,
        start_yaw_range=configs.between(0.0, np.pi), start_joint_speed=configs.NON_NEGATIVE)

    def __post_init__(self):
        configs.check_fields(self)
        geometry.axis_indices(self.grasp_axes)
        concept.check_bonus('bonus', self.bonus, self.w_theta + self.w_d, self.step_limit)


class OrientConcept(concept.ConceptDefinition):
    """Orient's definition, shared by its task and by concept networks."""

    name = 'orient'
    controlled_joints = concept.ARM_JOINTS

    def __init__(self, config: OrientConfig = OrientConfig()):
        super().__init__(config)
        self._axes, self._theta_xy_max = shaping.grasp_axes(config)
        self._measure = concept.LatestWorldValue(self._measurement)

    def hard_coded_velocities(self):
        velocities = np.zeros(constants.NUM_JOINTS)
        velocities[constants.NUM_ARM_JOINTS:] = -constants.FINGER_VELOCITY_LIMIT  # Fingers extend maximally.
        return velocities

    def goal(self, world):
        """The point 1.5 cm above the prism's centre."""
        return world.prism_pos + np.array([0., 0., self.config.pre_grasp_height])

    def begin(self, world):
        return {'theta_xy_start': self.errors(world)[1]}

    def _measurement(self, world):
        """(the finger line's angles to the prism's axes, `errors`) of `world`; `_measure` keeps the
        latest, as features, reward and terminals each ask about one world state."""
        angles = geometry.line_axis_angles(geometry.finger_line(world.pinch_xmat), world.prism_xmat)
        theta_xy, theta_z = geometry.alignment_error(angles, self._axes)
        distance = geometry.distance(world.pinch_pos, self.goal(world))
        return angles, (distance, theta_xy, theta_z)

    def _angles(self, world):
        return self._measure(world)[0]

    def feature_sizes(self):
        sizes = collections.OrderedDict(arm_joint_sin_cos=12, arm_joint_vel=6, prism_pose=7,
                                        finger_line_angles=3, pinch_to_goal_distance=1, pinch_to_goal=3)
        if self.config.signed_finger_line:
            sizes['finger_line_yaw_pitch'] = 2
        return sizes

    def features(self, world, context):
        del context  # Unused.
        arm = slice(0, constants.NUM_ARM_JOINTS)
        to_goal = self.goal(world) - world.pinch_pos
        features = collections.OrderedDict(
            arm_joint_sin_cos=concept.joint_sin_cos(world.joint_pos[arm]),
            arm_joint_vel=world.joint_vel[arm].copy(),
            prism_pose=np.concatenate([world.prism_pos, world.prism_quat]),
            finger_line_angles=self._angles(world) / 90.0,
            pinch_to_goal_distance=np.array([np.sqrt(to_goal @ to_goal)]),
            pinch_to_goal=to_goal)
        if self.config.signed_finger_line:
            features['finger_line_yaw_pitch'] = concept.finger_line_yaw_pitch(world, self._axes)
        return features

    def errors(self, world):
        """(distance to the goal, theta_xy, theta_z) of the current state."""
        return self._measure(world)[1]

    def succeeded(self, world, context):
        del context  # Unused.
        d, theta_xy, _ = self.errors(world)
        return d < self.config.distance_tolerance and theta_xy < self.config.angle_tolerance

    def failure(self, world, context):
        c = self.config
        d, theta_xy, _ = self.errors(world)
        if d > c.d_max:
            return concept.Outcome.HAND_TOO_FAR
        if geometry.tilt_degrees(world.prism_xmat) > c.tip_limit:
            return concept.Outcome.PRISM_TIPPED
        if c.turn_away_margin is not None and theta_xy > context['theta_xy_start'] + c.turn_away_margin:
            return concept.Outcome.TURNED_AWAY
        if (c.misaligned_height is not None and theta_xy > c.misaligned_angle
                and world.pinch_pos[2] - self.goal(world)[2] < c.misaligned_height):
            return concept.Outcome.DESCENDED_MISALIGNED
        return None

    def measure(self, outcome, world, context):
        c, o = self.config, concept.Outcome
        d, theta_xy, _ = self.errors(world)
        if outcome is o.HAND_TOO_FAR:
            return (concept.Measurement('distance to the goal', d, '>', c.d_max, 'm'),)
        if outcome is o.PRISM_TIPPED:
            return (concept.tilt(world, c.tip_limit),)
        if outcome is o.TURNED_AWAY and c.turn_away_margin is not None:
            return (concept.Measurement('finger line off the prism', theta_xy, '>',
                                        context['theta_xy_start'] + c.turn_away_margin, 'degrees'),)
        if outcome is o.DESCENDED_MISALIGNED and c.misaligned_height is not None:
            return (concept.Measurement('finger line off the prism', theta_xy, '>', c.misaligned_angle, 'degrees'),
                    concept.Measurement('height above the goal', float(world.pinch_pos[2] - self.goal(world)[2]),
                                        '<', c.misaligned_height, 'm'))
        return ()

    def reward(self, world, context, t):
        del context  # Unused.
        c = self.config
        decay = concept.step_decay(t, c.step_limit)
        d, theta_xy, theta_z = self.errors(world)
        if d < c.distance_tolerance and theta_xy < c.angle_tolerance:
            return decay * c.bonus
        return decay * shaping.align_and_reach(c, d, theta_xy, theta_z, self._theta_xy_max)

    def reward_bounds(self):
        # Below 0 only where two grasp axes are allowed (`shaping.lowest_align_and_reach`).
        return shaping.lowest_align_and_reach(self.config, self._theta_xy_max), self.config.bonus


def start_state(config: OrientConfig):
    """Where Staging-1 ends: props on the table, the open hand in the working area above the prism."""

    definition = OrientConcept(config)

    def initialize(physics, world, poser, random_state):
        prism, cube = initializers.sample_prop_poses(random_state)
        initializers.place_props_on_table(physics, world, prism, cube)
        target = (np.array([prism[0], prism[1], constants.PRISM_HALF_SIZE[2] + config.start_height])
                  + initializers.uniform_in_ball(random_state, config.start_range))
        yaw = random_state.uniform(-1, 1) * config.start_yaw_range
        initializers.place_hand(physics, world, poser, random_state, target, yaw,
                                constants.FINGERS_OPEN_QPOS, definition.hard_coded_velocities(),
                                joint_speed=config.start_joint_speed)

    return initialize
