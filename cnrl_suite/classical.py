"""Classical concepts: IK-based Staging-1 and Staging-2, and scripted Orient, Lift and Stack.

Each controller solves dm_control's inverse kinematics once per stage, on one scratch physics shared by
the process, and then servos the joints there: `clip(gain * wrap(q_target - q))`. dm_control's solver
copies the physics on every call (about 3 ms); solving in place on the scratch copy, and only when a
stage begins, keeps IK out of the per-step cost.

The scripted Orient, Lift and Stack use the very definitions their learned versions are trained with
(rewards, success, validity, limits), so they serve as baselines, start-state generators and fixtures.
"""

import collections
import dataclasses
import functools
import math

from absl import logging as absl_logging
from dm_control import mjcf
import numpy as np

from tasks import grasp_and_stack
from tasks import lift as lift_module
from tasks import orient as orient_module
from tasks import stack as stack_module
from tasks.shared import concept
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import initializers
from tasks.shared import world as world_module

_ARM = slice(0, constants.NUM_ARM_JOINTS)
SERVO_GAIN = 10.0  # Joint P-gain, 1/s: a 20 cm move settles in about 15 control steps at 20 Hz.


class Kinematics:
    """A scratch physics of the JACO world for IK: its props do not matter, only the arm's joints."""

    def __init__(self):
        self.world = world_module.World()
        self.physics = mjcf.Physics.from_mjcf_model(self.world.arena.mjcf_model)
        self.world.bind(self.physics)
        self._poser = initializers.ArmPoser(self.world)
        self.solves = 0  # How many IK solves this process has done (the README reports per episode).
        self.retries = 0  # How many of them stalled and were solved again from the home pose.

    def solve(self, world, pinch_pos, yaw=None, num_joints=None, start=None) -> np.ndarray:
        """Arm joint angles reaching `pinch_pos`, pointing down at `yaw` (free if None).

        The solve starts from `start` (six arm angles; the current joints of `world` by default) so that
        the solution stays near that configuration. Started near a wrist singularity the solver can
        stall centimetres short (3% of Staging-2's carries in the two-level network); then it solves
        again from the home pose and keeps the better of the two.
        """
        self.solves += 1
        quat = None if yaw is None else initializers.pinch_down_quat(yaw)
        start = world.joint_pos[_ARM] if start is None else np.asarray(start)
        self.physics.data.qpos[self.world.indices['qpos']] = world.joint_pos
        pinch_pos = np.asarray(pinch_pos)
        # An unreachable target is normal here (the controller servos towards the closest pose), so
        # dm_control's "failed to converge" warning is silenced for the call.
        verbosity = absl_logging.get_verbosity()
        absl_logging.set_verbosity(absl_logging.ERROR)
        try:
            qpos, converged, error = self._poser.solve_with_error(self.physics, pinch_pos, quat, start,
                                                                  num_joints)
            if converged:
                return qpos
            self.retries += 1
            home = start.copy()
            home[:num_joints] = constants.HOME_ARM_QPOS[:num_joints]
            retry, _, retry_error = self._poser.solve_with_error(self.physics, pinch_pos, quat, home,
                                                                 num_joints)
            return retry if retry_error < error else qpos
        finally:
            absl_logging.set_verbosity(verbosity)


@functools.lru_cache(maxsize=1)
def shared_kinematics() -> Kinematics:
    return Kinematics()


def wrap(angle):
    """Angles to (-pi, pi]: joints 1, 4, 5 and 6 have no limits, so errors must take the short way."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def servo(q_target, q, joints=_ARM, gain=SERVO_GAIN):
    """Velocity commands for arm joints `joints` towards the six angles `q_target`."""
    limits = constants.ARM_VELOCITY_LIMITS[joints]
    return np.clip(gain * wrap(q_target[joints] - q[joints]), -limits, limits)


def pinch_yaw(world) -> float:
    """Yaw of the pinch frame about world z (0 when its x axis, the finger line, is world +y)."""
    line = geometry.finger_line(world.pinch_xmat)
    return math.atan2(-line[0], line[1])


def nearest_yaw(target: float, current: float, period: float) -> float:
    """The yaw equal to `target` modulo `period` that is closest to `current`."""
    return current + (target - current + period / 2) % period - period / 2


def body_yaw(quat) -> float:
    return 2 * math.atan2(quat[3], quat[0])


def _reached(world, point, tolerance):
    return geometry.distance(world.pinch_pos, point) < tolerance


# Definitions of the staging concepts: IK concepts have validity regions and limits too.

@dataclasses.dataclass(frozen=True)
class StagingConfig:
    step_limit: int = constants.SUBTASK_STEP_LIMIT
    tolerance: float = 0.015  # Success radius, inside the next concept's 2 cm start area, in metres.
    tip_limit: float = 15.0  # Degrees.
    hand_distance_max: float = 0.1  # Staging-2: pinch point to prism beyond which the prism is lost.
    finger_close_command: float = stack_module.StackConfig().finger_close_command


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
        return _reached(world, self.target(world), self.config.tolerance)

    def failure(self, world, context):
        if geometry.tilt_degrees(world.prism_xmat) > self.config.tip_limit:
            return concept.Outcome.PRISM_TIPPED
        if world.prism_pos[2] - constants.PRISM_HALF_SIZE[2] > 0.01:
            return concept.Outcome.PRISM_OFF_TABLE  # Staging-1 is for a prism resting on the table.
        return None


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

    def can_start(self, world):
        return self._lift.succeeded(world, {}) and super().can_start(world)


# Controllers. Each returns its concept's action (Table 2) from the world state.

class _Waypoints:
    """Servo through IK targets in turn; move on when the pinch point is within `tolerance` of one (and,
    with `joint_tolerance`, every arm joint within that many radians of its IK angle: turned, too)."""

    def __init__(self, tolerance=0.01, joint_tolerance=None):
        self._tolerance = tolerance
        self._joint_tolerance = joint_tolerance
        self._targets = []  # (pinch point, joint angles)

    def plan(self, world, points, yaw):
        """Solves each point from the previous one's angles, so that consecutive targets stay on one
        branch of the arm's solutions (solved each from the current joints, the wrist could take the
        long way round between them)."""
        kinematics = shared_kinematics()
        self._targets, joints = [], world.joint_pos[_ARM]
        for point in points:
            joints = kinematics.solve(world, point, yaw, start=joints)
            self._targets.append((point, joints))

    def _arrived(self, world, target):
        point, joints = target
        if not _reached(world, point, self._tolerance):
            return False
        return (self._joint_tolerance is None
                or np.max(np.abs(wrap(joints[_ARM] - world.joint_pos[_ARM]))) < self._joint_tolerance)

    def settled_at_end(self, world, joint_tolerance=0.02) -> bool:
        """Whether only the last target is left and every arm joint is within `joint_tolerance`
        radians of its IK angles: the servo has done what it can."""
        return (len(self._targets) == 1
                and np.max(np.abs(wrap(self._targets[0][1][_ARM] - world.joint_pos[_ARM]))) < joint_tolerance)

    def __call__(self, world):
        while len(self._targets) > 1 and self._arrived(world, self._targets[0]):
            self._targets.pop(0)
        return servo(self._targets[0][1], world.joint_pos)


class Staging1Controller:
    """IK to the Staging-1 point, hand pointing down at yaw 0, fingers open."""

    def __init__(self):
        self._definition = Staging1Concept()
        self._path = _Waypoints()

    def reset(self, world):
        self._path.plan(world, [self._definition.target(world)], yaw=0.0)

    def __call__(self, world):
        return self._path(world)


class Staging2Controller:
    """Lifts the held prism clear, carries it to the Staging-2 point, keeping the hand's yaw."""

    def __init__(self, clearance=0.1):
        self._definition = Staging2Concept()
        self._clearance = clearance  # Height of the carry above the table, for the prism's bottom, m.
        self._path = _Waypoints(tolerance=0.02)

    def reset(self, world):
        offset = world.pinch_pos - world.prism_bottom_pos  # The prism moves with the hand.
        target = self._definition.target(world)
        lift_to = np.array([*world.prism_bottom_pos[:2], max(self._clearance, target[2])])
        above = np.array([*target[:2], max(self._clearance, target[2])])
        self._yaw = pinch_yaw(world)
        self._path.plan(world, [lift_to + offset, above + offset, target + offset], yaw=self._yaw)

    def __call__(self, world):
        if self._path.settled_at_end(world) and not self._definition.succeeded(world, None):
            # The prism swung in the grip on a long carry (up to 3 cm): aim again with its offset now.
            offset = world.pinch_pos - world.prism_bottom_pos
            self._path.plan(world, [self._definition.target(world) + offset], yaw=self._yaw)
        return self._path(world)


class ScriptedOrient:
    """Turns the open hand to the prism's grasp axis above it, then descends to Orient's goal."""

    def __init__(self, config=orient_module.OrientConfig()):
        self._definition = orient_module.OrientConcept(config)
        # The wrist turns slower than the arm descends: wait above until it has (Orient's
        # misaligned_height ends a descent begun unturned).
        self._path = _Waypoints(tolerance=0.01, joint_tolerance=0.1)

    def reset(self, world):
        goal = self._definition.goal(world)
        period = math.pi if len(self._definition.config.grasp_axes) == 1 else math.pi / 2
        yaw = nearest_yaw(body_yaw(world.prism_quat), pinch_yaw(world), period)
        self._path.plan(world, [goal + np.array([0., 0., 0.04]), goal], yaw)

    def __call__(self, world):
        return self._path(world)


class ScriptedLift:
    """Closes the opposed fingers until pinched, then raises the prism straight up with joints 1-3.

    Joints 1-3 alone turn the hand as they lift, and servoing them to one far IK target swings the
    prism sideways out of Lift's 2 cm cylinder; so while lifting it re-solves, each step, for a
    setpoint `lead` above the pinch point on the vertical through where the lift began.
    """

    def __init__(self, config=lift_module.LiftConfig(), lead=0.03, close_steps=40):
        self._definition = lift_module.LiftConcept(config)
        self._lead = lead
        self._close_steps = close_steps
        self._steps = 0
        self._lift_axis = None  # (x, y) of the vertical the pinch point rises along.

    def reset(self, world):
        self._steps = 0
        self._lift_axis = None

    def __call__(self, world):
        self._steps += 1
        fingers = np.full(2, constants.FINGER_VELOCITY_LIMIT)
        pinched = self._definition.pinch(world) < self._definition.config.pinch_threshold
        settled = (abs(world.joint_vel[lift_module.THUMB]) < 0.05
                   and abs(world.joint_vel[lift_module.FINGER_3]) < 0.05)
        if self._lift_axis is None and ((pinched and settled) or self._steps >= self._close_steps):
            self._lift_axis = world.pinch_pos[:2].copy()
        if self._lift_axis is None:
            return np.concatenate([np.zeros(3), fingers])
        setpoint = np.array([*self._lift_axis, world.pinch_pos[2] + self._lead])
        target = shared_kinematics().solve(world, setpoint, yaw=None, num_joints=3)
        return np.concatenate([servo(target, world.joint_pos, slice(0, 3), gain=5.0), fingers])


class ScriptedStack:
    """Lines the finger line up with the cube's nearest face axis above it, then lowers the prism on."""

    def __init__(self, config=stack_module.StackConfig()):
        self._definition = stack_module.StackConcept(config)
        self._path = _Waypoints(tolerance=0.008)

    def reset(self, world):
        offset = world.pinch_pos - world.prism_bottom_pos
        goal = world.cube_top_pos + np.array([0., 0., -0.003])  # Just into contact.
        yaw = nearest_yaw(body_yaw(world.cube_quat), pinch_yaw(world), math.pi / 2)
        self._path.plan(world, [goal + offset + np.array([0., 0., 0.02]), goal + offset], yaw)

    def __call__(self, world):
        return self._path(world)
