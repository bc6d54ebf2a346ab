"""Stack: bring the held prism down onto the cube, lined up with it.

Starts where Staging-2 ends: the prism grasped and held in the working area above the cube. Reward,
Appendix A; terminals, Appendix B; state, Table 1; action, Table 2 (six arm joints; the fingers close
with moderate force).
"""

import collections
import dataclasses
from typing import Optional, Tuple, Union

import mujoco
import numpy as np

from tasks.shared import concept
from tasks.shared import configs
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import initializers
from tasks.shared import recorded_starts
from tasks.shared import shaping
from tasks.shared import world as world_module


@dataclasses.dataclass(frozen=True)
class StackConfig:
    """Every constant of the Stack concept. Paper values where it gives them; our choices say so."""
    step_limit: int = constants.SUBTASK_STEP_LIMIT  # Paper.
    alpha_theta: float = 0.4  # Paper (shared with Orient).
    alpha_d: float = 0.4  # Paper gives none; the sharpness of the angle.
    w_theta: float = 0.5  # Choice: best shaped reward 1.
    w_d: float = 0.5
    bonus: float = 50.0  # Choice: exceeds (step_limit + 1) / 2 = 25.5.
    grasp_axes: Tuple[str, ...] = ('x', 'y')  # The cube is symmetric in x and y: the paper's formula as written.
    distance_tolerance: float = 0.01  # eps_d: prism bottom to cube top, in metres. Choice.
    angle_tolerance: float = 10.0  # eps_theta, in degrees. Choice.
    d_max: float = 0.25  # Prism bottom to cube top beyond which the episode ends, in metres. Choice.
    # Guiding terminal, off (None) by default: the episode ends if the prism's bottom comes lower than
    # this many metres above the cube's top while it is more than misaligned_offset off the top's centre
    # horizontally or its finger line is more than misaligned_angle off the cube's faces: lowered there,
    # the prism meets the cube's edge and shifts in the grip. Choice.
    misaligned_height: Optional[float] = None
    misaligned_offset: float = 0.01  # In metres (eps_d). Choice.
    misaligned_angle: float = 20.0  # In degrees. Choice.
    # Moderate grip: a velocity command of c gives a stall torque of 10 c N m (kv 10, capped at 1 N m).
    finger_close_command: float = 0.05
    # Start: where Staging-2 ends, the prism's bottom in a working area start_height above the cube top.
    start_height: float = 0.05  # In metres. Choice.
    start_range: float = 0.02  # Radius of that working area, in metres (Staging-2's tolerance). Choice.
    start_yaw_range: float = 0.5  # Prism yaw about the cube's, +-rad. Choice.
    start_tilt: float = 0.0  # Largest tilt of the hand from pointing down, rad. Choice.
    start_joint_speed: float = 0.3  # Std of the arm joints' start velocities (Staging-2 hands over at
    # 0.2-1.5 rad/s), rad/s.
    # The prism in the hand as Lift leaves it (measured in the two-level network: finger 2 open, the
    # prism's centre 0.7-2 cm below the pinch point, turned up to 28 degrees about the finger line, 45
    # at the extremes). `python -m launch.handoffs --concept stack` compares these starts with the
    # network's hand-offs (starts widened to cover them all: docs/experiments.md).
    num_grasps: int = 4  # Grasps formed at the first reset, pinch points spread over grasp_heights.
    grasp_heights: Tuple[float, ...] = (0.0, 0.015)  # Pinch point above the prism's centre when closing, metres.
    grasp_slide_range: float = 0.006  # Prism slid along its long axis in the grip, +-metres.
    grasp_drop_range: float = 0.012  # Prism slid away from the palm in the grip, up to metres.
    grasp_pivot_range: float = np.radians(30.0)  # Prism turned about the finger line, +-rad.
    # Choice, off (None) by default: an npz of physics states recorded at the network's Stack
    # activations (`python -m launch.handoffs --concept stack --save-starts FILE`), or a tuple of them,
    # from which recorded_start_share of the resets start instead of the parametric starts above.
    recorded_starts: Optional[Union[str, Tuple[str, ...]]] = None
    recorded_start_share: float = 0.5
    # Choice, off by default (Table 1): also observe the finger line's signed yaw and pitch against the
    # cube's nearest face, in degrees / 90, as Orient's and Lift's options of this name do; otherwise
    # the policy must work out from the prism's and cube's quaternions which way to turn the wrist (what
    # it changed: docs/results.md, "What Stack does when it fails").
    signed_finger_line: bool = False
    # Choice, off by default (Table 1): cube_pose gives the cube's orientation as whichever of its four
    # quarter turns about the vertical (the cube looks the same in each) has its x axis nearest the
    # finger line, so that the face to line up with is always within 45 degrees of the cube's x axis.
    cube_pose_nearest_finger_line: bool = False

    FIELD_BOUNDS = dict(
        step_limit=configs.COUNT, alpha_theta=configs.POSITIVE, alpha_d=configs.POSITIVE,
        w_theta=configs.NON_NEGATIVE, w_d=configs.NON_NEGATIVE, bonus=configs.POSITIVE,
        grasp_axes=configs.one_of('x', 'y', 'z'), distance_tolerance=configs.POSITIVE,
        angle_tolerance=configs.DEGREES, d_max=configs.POSITIVE, misaligned_height=configs.POSITIVE,
        misaligned_offset=configs.NON_NEGATIVE, misaligned_angle=configs.DEGREES,
        finger_close_command=configs.FINGER_COMMAND,
        start_height=configs.POSITIVE, start_range=configs.NON_NEGATIVE,
        start_yaw_range=configs.between(0.0, np.pi), start_tilt=configs.between(0.0, np.pi / 2),
        start_joint_speed=configs.NON_NEGATIVE, num_grasps=configs.COUNT, grasp_heights=configs.between(-0.03, 0.03),
        grasp_slide_range=configs.NON_NEGATIVE, grasp_drop_range=configs.NON_NEGATIVE,
        grasp_pivot_range=configs.between(0.0, np.pi), recorded_start_share=configs.UNIT_INTERVAL)

    def __post_init__(self):
        configs.check_fields(self)
        if not self.grasp_heights:
            raise ValueError('`grasp_heights` must hold at least one height, got ()')
        geometry.axis_indices(self.grasp_axes)
        concept.check_bonus('bonus', self.bonus, self.w_theta + self.w_d, self.step_limit)


class StackConcept(concept.ConceptDefinition):
    """Stack's definition, shared by its task and by concept networks."""

    name = 'stack'
    controlled_joints = concept.ARM_JOINTS

    def __init__(self, config: StackConfig = StackConfig()):
        super().__init__(config)
        self._axes, self._theta_xy_max = shaping.grasp_axes(config)

    def hard_coded_velocities(self):
        velocities = np.zeros(constants.NUM_JOINTS)
        velocities[constants.NUM_ARM_JOINTS:] = self.config.finger_close_command
        return velocities

    def feature_sizes(self):
        sizes = collections.OrderedDict(arm_joint_sin_cos=12, arm_joint_vel=6, prism_pose=7, cube_pose=7,
                                        prism_to_cube_distance=1, prism_to_cube=3)
        if self.config.signed_finger_line:
            sizes['finger_line_yaw_pitch'] = 2
        return sizes

    def features(self, world, context):
        del context  # Unused.
        arm = slice(0, constants.NUM_ARM_JOINTS)
        to_cube = world.cube_top_pos - world.prism_bottom_pos
        features = collections.OrderedDict(
            arm_joint_sin_cos=concept.joint_sin_cos(world.joint_pos[arm]),
            arm_joint_vel=world.joint_vel[arm].copy(),
            prism_pose=np.concatenate([world.prism_pos, world.prism_quat]),
            cube_pose=np.concatenate([world.cube_pos, self.cube_quat(world)]),
            prism_to_cube_distance=np.array([np.sqrt(to_cube @ to_cube)]),
            prism_to_cube=to_cube)
        if self.config.signed_finger_line:
            features['finger_line_yaw_pitch'] = concept.finger_line_yaw_pitch(world, self._axes,
                                                                              world.cube_xmat)
        return features

    def cube_quat(self, world) -> np.ndarray:
        """The cube's orientation as cube_pose gives it (`cube_pose_nearest_finger_line`)."""
        if not self.config.cube_pose_nearest_finger_line:
            return world.cube_quat.copy()
        return geometry.quarter_turn_nearest_line(world.cube_quat, world.cube_xmat,
                                                  geometry.finger_line(world.pinch_xmat))

    def errors(self, world):
        """(prism bottom to cube top, theta_xy, theta_z), the finger line measured in the cube's frame."""
        line = geometry.finger_line(world.pinch_xmat)
        angles = geometry.line_axis_angles(line, world.cube_xmat)
        theta_xy, theta_z = geometry.alignment_error(angles, self._axes)
        return geometry.distance(world.prism_bottom_pos, world.cube_top_pos), theta_xy, theta_z

    def _stacked(self, d, theta_xy, world):
        return (d < self.config.distance_tolerance and theta_xy < self.config.angle_tolerance
                and world.contacts[world_module.CONTACT_PRISM_CUBE] > 0)

    def succeeded(self, world, context):
        del context  # Unused.
        if not world.contacts[world_module.CONTACT_PRISM_CUBE]:
            return False  # Cheap test first: the full task asks this every step.
        d, theta_xy, _ = self.errors(world)
        return self._stacked(d, theta_xy, world)

    def failure(self, world, context):
        del context  # Unused.
        c = self.config
        to_cube = world.cube_top_pos - world.prism_bottom_pos
        if np.sqrt(to_cube @ to_cube) > c.d_max:
            return concept.Outcome.PRISM_TOO_FAR_FROM_CUBE
        if world.contacts[world_module.CONTACT_PRISM_TABLE] > 0:
            return concept.Outcome.PRISM_TOUCHED_TABLE
        if c.misaligned_height is not None and -to_cube[2] < c.misaligned_height:
            if np.sqrt(to_cube[:2] @ to_cube[:2]) > c.misaligned_offset or self.errors(world)[1] > c.misaligned_angle:
                return concept.Outcome.DESCENDED_MISALIGNED
        return None

    def measure(self, outcome, world, context):
        del context  # Unused.
        c, o = self.config, concept.Outcome
        to_cube = world.cube_top_pos - world.prism_bottom_pos
        if outcome is o.PRISM_TOO_FAR_FROM_CUBE:
            return (concept.Measurement('prism to the cube top', float(np.sqrt(to_cube @ to_cube)), '>', c.d_max,
                                        'm'),)
        if outcome is o.PRISM_TOUCHED_TABLE:
            return (concept.Measurement('prism-table contacts', float(world.contacts[world_module.CONTACT_PRISM_TABLE]),
                                        '>', 0),)
        if outcome is o.DESCENDED_MISALIGNED and c.misaligned_height is not None:
            offset = concept.Measurement('prism off the cube top', float(np.sqrt(to_cube[:2] @ to_cube[:2])), '>',
                                         c.misaligned_offset, 'm')
            angle = concept.Measurement('finger line off the cube', self.errors(world)[1], '>', c.misaligned_angle,
                                        'degrees')
            height = concept.Measurement('height above the cube top', float(-to_cube[2]), '<', c.misaligned_height,
                                         'm')
            return tuple(m for m in (offset, angle) if m.holds)[:1] + (height,)
        return ()

    def reward(self, world, context, t):
        del context  # Unused.
        c = self.config
        decay = concept.step_decay(t, c.step_limit)
        d, theta_xy, theta_z = self.errors(world)
        if self._stacked(d, theta_xy, world):
            return decay * c.bonus
        return decay * shaping.align_and_reach(c, d, theta_xy, theta_z, self._theta_xy_max)

    def reward_bounds(self):
        # Below 0 with the prism turned on end in the grip (`shaping.lowest_align_and_reach`).
        return shaping.lowest_align_and_reach(self.config, self._theta_xy_max), self.config.bonus


_CLOSE_COMMAND = 1.0  # Finger velocity command while forming a reference grasp, in rad/s.
_CLOSE_STEPS = 320  # Physics steps for the fingers to close on the prism from fully open (1.6 s).
_HOLD_STEPS = 20  # Physics steps at the holding command before the grasp is recorded.
_RAISE_WAYPOINTS = 10  # The closed hand is raised this many IK waypoints, so that the prism hangs,
_RAISE_WAYPOINT_STEPS = 10  # each this many physics steps apart,
_RAISE_SPEED = 0.1  # at this speed, in m/s (5 cm in all).


class ReferenceGrasps:
    """Grasps of the prism formed once in simulation, then reused to start every Stack episode.

    Forming a grasp takes about 2 s of simulated closing; a reset cannot afford that. So the first reset
    forms `heights` grasps as Lift leaves them: the open hand over a prism resting on the table, the
    pinch point `height` above its centre, closes the opposed fingers (finger 2 gets no command, as in
    Lift) and raises the prism so that it hangs in the grip. Each grasp records the finger angles and the
    prism's pose in the pinch frame. A reset picks one, slides the prism between the fingertips along
    its long axis by up to `slide_range` and away from the palm by up to `drop_range` (held nearer its
    top edge), and turns it about the finger line by up to `pivot_range` (a two-finger pinch holds the
    faces anywhere and lets the prism swing there), then places hand, fingers and prism in that relative
    configuration wherever the episode wants the prism held.
    """

    def __init__(self, heights=(0.015,), pivot_range: float = 0.0, slide_range: float = 0.0,
                 drop_range: float = 0.0):
        self.heights = tuple(heights)
        self.pivot_range = pivot_range
        self.slide_range = slide_range
        self.drop_range = drop_range
        self.grasps = []  # (finger qpos, prism position in the pinch frame, prism quat in it).

    def ensure(self, physics, world, poser, random_state, grip_command):
        if not self.grasps:
            self.grasps = [self._form(physics, world, poser, random_state, height, grip_command)
                           for height in self.heights]

    def _form(self, physics, world, poser, random_state, height, grip_command):
        prism_centre = np.array([*constants.PRISM_NOMINAL_XY, constants.PRISM_HALF_SIZE[2]])
        initializers.place_props_on_table(physics, world, [*constants.PRISM_NOMINAL_XY, 0.],
                                          [*constants.CUBE_NOMINAL_XY, 0.])
        pinch_quat = initializers.pinch_down_quat(0.)
        arm_qpos = poser.solve(physics, prism_centre + [0., 0., height], pinch_quat)
        initializers.set_arm(physics, world, arm_qpos, constants.FINGERS_OPEN_QPOS, random_state,
                             noise=False)
        grip = np.zeros(constants.NUM_JOINTS)
        grip[[constants.NUM_ARM_JOINTS, constants.NUM_ARM_JOINTS + 2]] = _CLOSE_COMMAND  # Fingers 1, 3.
        initializers.settle(physics, world, grip, num_steps=_CLOSE_STEPS)
        grip[constants.NUM_ARM_JOINTS:] = grip_command
        initializers.settle(physics, world, grip, num_steps=_HOLD_STEPS)
        start = world.snapshot(physics).pinch_pos
        arm = world.indices['qpos'][:constants.NUM_ARM_JOINTS]
        waypoint_seconds = _RAISE_WAYPOINT_STEPS * physics.model.opt.timestep
        for waypoint in range(1, _RAISE_WAYPOINTS + 1):  # Raise the hand straight up, servoing by IK.
            target = start + [0., 0., _RAISE_SPEED * waypoint_seconds * waypoint]
            target_qpos = poser.solve(physics, target, pinch_quat, start_qpos=physics.data.qpos[arm],
                                      require_success=False)
            grip[:constants.NUM_ARM_JOINTS] = (target_qpos - physics.data.qpos[arm]) / waypoint_seconds
            initializers.settle(physics, world, grip, num_steps=_RAISE_WAYPOINT_STEPS)
        state = world.snapshot(physics)
        if not (state.contacts[world_module.CONTACT_PRISM_HAND]
                and state.prism_pos[2] > constants.PRISM_HALF_SIZE[2] + 0.01):
            raise RuntimeError(f'the reference grasp {height} m above the prism did not lift it')
        pinch_rotation = state.pinch_xmat.reshape(3, 3)
        pinch_quat = np.empty(4)
        mujoco.mju_mat2Quat(pinch_quat, state.pinch_xmat)
        inverse_pinch_quat, prism_quat_in_pinch = np.empty(4), np.empty(4)
        mujoco.mju_negQuat(inverse_pinch_quat, pinch_quat)
        mujoco.mju_mulQuat(prism_quat_in_pinch, inverse_pinch_quat, state.prism_quat)
        return (state.joint_pos[constants.NUM_ARM_JOINTS:].copy(),
                pinch_rotation.T @ (state.prism_pos - state.pinch_pos), prism_quat_in_pinch)

    def place(self, physics, world, poser, random_state, prism_centre, prism_yaw, tilt=0.0):
        """Puts the hand around the prism so that the prism's centre is at `prism_centre`, yaw `prism_yaw`.

        The hand is tilted from pointing down by up to `tilt` radians, the prism with it.
        """
        finger_qpos, prism_pos_in_pinch, prism_quat_in_pinch = self.grasps[
            random_state.randint(len(self.grasps))]
        prism_axes = np.empty(9)
        mujoco.mju_quat2Mat(prism_axes, prism_quat_in_pinch)
        prism_axes = prism_axes.reshape(3, 3)
        away_from_palm = prism_axes[:, 2] * np.sign(prism_axes[2, 2])  # The pinch frame's z is away.
        prism_pos_in_pinch = (prism_pos_in_pinch
                              + prism_axes[:, 0] * random_state.uniform(-1, 1) * self.slide_range
                              + away_from_palm * random_state.uniform(0, 1) * self.drop_range)
        pivot = np.empty(4)  # About the finger line, the pinch frame's x axis.
        mujoco.mju_axisAngle2Quat(pivot, np.array([1., 0., 0.]),
                                  random_state.uniform(-1, 1) * self.pivot_range)
        pivot_rotation = np.empty(9)
        mujoco.mju_quat2Mat(pivot_rotation, pivot)
        prism_pos_in_pinch = pivot_rotation.reshape(3, 3) @ prism_pos_in_pinch
        pivoted = np.empty(4)
        mujoco.mju_mulQuat(pivoted, pivot, prism_quat_in_pinch)
        pinch_quat = initializers.pinch_down_quat(prism_yaw)
        if tilt:  # Untilted starts draw no tilt: the same starts as a task without the option.
            pinch_quat = initializers.tilted(pinch_quat, random_state, tilt)
        pinch_rotation = np.empty(9)
        mujoco.mju_quat2Mat(pinch_rotation, pinch_quat)
        pinch = prism_centre - pinch_rotation.reshape(3, 3) @ prism_pos_in_pinch
        arm_qpos = poser.solve(physics, pinch, pinch_quat)
        initializers.set_arm(physics, world, arm_qpos, finger_qpos, random_state, noise=False)
        prism_quat = np.empty(4)
        mujoco.mju_mulQuat(prism_quat, pinch_quat, pivoted)
        indices = world.indices
        # The IK residual is below a micrometre, so the prism sits in the fingers as it did when recorded.
        mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
        actual_pinch = physics.data.site_xpos[indices['pinch']]
        actual_rotation = physics.data.site_xmat[indices['pinch']].reshape(3, 3)
        initializers.set_free_body(physics, indices['prism_qpos'], indices['prism_qvel'],
                                   actual_pinch + actual_rotation @ prism_pos_in_pinch, prism_quat)


def start_state(config: StackConfig):
    """Where Staging-2 ends: the prism held in the working area above the cube."""
    definition = StackConcept(config)
    grasp = ReferenceGrasps(np.linspace(*config.grasp_heights, config.num_grasps), config.grasp_pivot_range,
                            config.grasp_slide_range, config.grasp_drop_range)

    def initialize(physics, world, poser, random_state):
        grasp.ensure(physics, world, poser, random_state, config.finger_close_command)
        prism, cube = initializers.sample_prop_poses(random_state)
        initializers.place_props_on_table(physics, world, prism, cube)
        cube_top = np.array([cube[0], cube[1], 2 * constants.CUBE_HALF_SIZE])
        prism_centre = (cube_top + np.array([0., 0., config.start_height + constants.PRISM_HALF_SIZE[2]])
                        + initializers.uniform_in_ball(random_state, config.start_range))
        prism_yaw = cube[2] + random_state.uniform(-1, 1) * config.start_yaw_range
        grasp.place(physics, world, poser, random_state, prism_centre, prism_yaw, config.start_tilt)
        initializers.settle(physics, world, definition.hard_coded_velocities(),
                            num_steps=initializers.SETTLE_STEPS)
        initializers.add_joint_velocity_noise(physics, world, random_state, config.start_joint_speed)

    return recorded_starts.or_parametric(initialize, config.recorded_starts, config.recorded_start_share)
