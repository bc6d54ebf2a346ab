"""Classical controllers: IK-based Staging-1, Staging-2 and Restack, and scripted Orient, Lift and Stack.

Each controller solves IK once per stage (`cnrl_suite.kinematics`) and servos the joints there. The
scripted Orient, Lift and Stack use the very definitions their learned versions are trained with
(rewards, success, validity, limits), so they serve as baselines, start-state generators and fixtures.
"""

import math

import numpy as np

from cnrl_suite import kinematics
from cnrl_suite import staging
from tasks import lift as lift_module
from tasks import orient as orient_module
from tasks import stack as stack_module
from tasks.shared import constants

_ARM = kinematics.ARM
_INTO_CONTACT = np.array([0., 0., 0.003])  # Where a prism is set down: its bottom just into the cube's top.

# Each controller returns its concept's action (Table 2) from the world state.

class _Waypoints:
    """Servo through IK targets in turn; move on when the pinch point is within `tolerance` of one (and,
    with `joint_tolerance`, every arm joint within that many radians of its IK angle: turned, too)."""

    def __init__(self, tolerance=0.01, joint_tolerance=None):
        self.tolerance = tolerance
        self._joint_tolerance = joint_tolerance
        self._targets = []  # (pinch point, joint angles)

    def plan(self, world, points, yaw):
        """Solves each point from the previous one's angles, so that consecutive targets stay on one
        branch of the arm's solutions (solved each from the current joints, the wrist could take the
        long way round between them)."""
        solver = kinematics.shared_kinematics()
        self._targets, joints = [], world.joint_pos[_ARM]
        for point in points:
            joints = solver.solve(world, point, yaw, start=joints)
            self._targets.append((point, joints))

    def _arrived(self, world, target):
        point, joints = target
        if not staging.reached(world, point, self.tolerance):
            return False
        return (self._joint_tolerance is None
                or np.max(np.abs(kinematics.wrap(joints[_ARM] - world.joint_pos[_ARM])))
                < self._joint_tolerance)

    def settled_at_end(self, world, joint_tolerance=0.02) -> bool:
        """Whether only the last target is left and every arm joint is within `joint_tolerance`
        radians of its IK angles: the servo has done what it can."""
        return (len(self._targets) == 1
                and np.max(np.abs(kinematics.wrap(self._targets[0][1][_ARM] - world.joint_pos[_ARM])))
                < joint_tolerance)

    def __call__(self, world):
        while len(self._targets) > 1 and self._arrived(world, self._targets[0]):
            self._targets.pop(0)
        return kinematics.servo(self._targets[0][1], world.joint_pos)


class Staging1Controller:
    """IK to the Staging-1 point, hand pointing down at yaw 0, fingers open."""

    def __init__(self):
        self._definition = staging.Staging1Concept()
        self._path = _Waypoints()

    def reset(self, world):
        self._path.plan(world, [self._definition.target(world)], yaw=0.0)

    def __call__(self, world):
        return self._path(world)


class Staging2Controller:
    """Lifts the held prism clear, carries it to the Staging-2 point, keeping the hand's yaw."""

    def __init__(self, clearance=0.1):
        self._definition = staging.Staging2Concept()
        self._clearance = clearance  # Height of the carry above the table, for the prism's bottom, m.
        self._path = _Waypoints(tolerance=0.02)

    def reset(self, world):
        offset = world.pinch_pos - world.prism_bottom_pos  # The prism moves with the hand.
        target = self._definition.target(world)
        lift_to = np.array([*world.prism_bottom_pos[:2], max(self._clearance, target[2])])
        above = np.array([*target[:2], max(self._clearance, target[2])])
        self._yaw = kinematics.pinch_yaw(world)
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
        yaw = kinematics.nearest_yaw(kinematics.body_yaw(world.prism_quat), kinematics.pinch_yaw(world),
                                     period)
        self._path.plan(world, [goal + np.array([0., 0., 0.04]), goal], yaw)

    def __call__(self, world):
        return self._path(world)


class ScriptedLift:
    """Lowers the open hand to a deep grasp and closes the opposed fingers until pinched, then raises
    the prism straight up with joints 1-3.

    Orient leaves the pinch point 1.5 cm above the prism's centre; closed there, the fingers hold the
    prism by its top edge and it slides out of the grip on Staging-2's carry. So while the fingers
    close, joints 1-3 lower the pinch point to `grasp_height` above the centre. Joints 1-3 alone turn
    the hand as they lift, and servoing them to one far IK target swings the prism sideways out of
    Lift's 2 cm cylinder; so while lifting it re-solves, each step, for a setpoint `lead` above the
    pinch point on the vertical through where the lift began.
    """

    def __init__(self, config=lift_module.LiftConfig(), lead=0.03, close_steps=40, grasp_height=0.0):
        self._definition = lift_module.LiftConcept(config)
        self._lead = lead
        self._close_steps = close_steps
        self._grasp_height = grasp_height  # Pinch point above the prism's centre while closing, m.
        self._steps = 0
        self._grasp_joints = None  # Joints 1-3 that put the pinch point at the grasp height.
        self._lift_axis = None  # (x, y) of the vertical the pinch point rises along.

    def reset(self, world):
        self._steps = 0
        self._lift_axis = None
        grasp_point = np.array([*world.pinch_pos[:2], world.prism_pos[2] + self._grasp_height])
        self._grasp_joints = kinematics.shared_kinematics().solve(world, grasp_point, yaw=None, num_joints=3)

    def __call__(self, world):
        self._steps += 1
        fingers = np.full(2, constants.FINGER_VELOCITY_LIMIT)
        pinched = self._definition.pinch(world) < self._definition.config.pinch_threshold
        settled = (abs(world.joint_vel[lift_module.THUMB]) < 0.05
                   and abs(world.joint_vel[lift_module.FINGER_3]) < 0.05)
        if self._lift_axis is None and ((pinched and settled) or self._steps >= self._close_steps):
            self._lift_axis = world.pinch_pos[:2].copy()
        if self._lift_axis is None:
            arm = kinematics.servo(self._grasp_joints, world.joint_pos, slice(0, 3), gain=5.0)
            return np.concatenate([arm, fingers])
        setpoint = np.array([*self._lift_axis, world.pinch_pos[2] + self._lead])
        target = kinematics.shared_kinematics().solve(world, setpoint, yaw=None, num_joints=3)
        return np.concatenate([kinematics.servo(target, world.joint_pos, slice(0, 3), gain=5.0), fingers])


class ScriptedStack:
    """Lines the finger line up with the cube's nearest face axis above it, then lowers the prism on."""

    def __init__(self, config=stack_module.StackConfig()):
        self._definition = stack_module.StackConcept(config)
        self._path = _Waypoints(tolerance=0.008)

    def reset(self, world):
        offset = world.pinch_pos - world.prism_bottom_pos
        goal = world.cube_top_pos - _INTO_CONTACT
        yaw = kinematics.nearest_yaw(kinematics.body_yaw(world.cube_quat), kinematics.pinch_yaw(world),
                                     math.pi / 2)
        self._path.plan(world, [goal + offset + np.array([0., 0., 0.02]), goal + offset], yaw)

    def __call__(self, world):
        return self._path(world)


class RestackController:
    """Lifts the prism `rise` straight up, carries it over the cube's top and lowers it on, the finger line
    turned to the cube's nearest face; each waypoint is aimed with the prism's offset in the hand when it
    becomes the target (lifted off the cube, the prism swings back in the grip). Set down unstacked, it
    lowers it again from `rise` over the cube. `config` is a `recovery.RestackConfig`."""

    def __init__(self, config):
        self._config = config
        self._stack = stack_module.StackConcept()
        self._path = _Waypoints(tolerance=0.008)
        self._phase = 0  # 0: rise, 1: over the cube, 2: down on it.

    def _points(self, world):
        down = world.cube_top_pos - _INTO_CONTACT
        return self._risen, down + np.array([0., 0., self._config.rise]), down

    def _aim(self, world):
        self._target = self._points(world)[self._phase] + world.pinch_pos - world.prism_bottom_pos
        self._path.plan(world, [self._target], self._yaw)

    def reset(self, world):
        self._yaw = kinematics.nearest_yaw(kinematics.body_yaw(world.cube_quat), kinematics.pinch_yaw(world),
                                           math.pi / 2)
        self._risen = world.prism_bottom_pos + np.array([0., 0., self._config.rise])
        self._phase = 0
        self._aim(world)

    def __call__(self, world):
        if self._phase < 2 and staging.reached(world, self._target, self._path.tolerance):
            self._phase += 1
            self._aim(world)
        elif self._phase == 2 and self._path.settled_at_end(world) and not self._stack.succeeded(world, None):
            self._phase = 1
            self._aim(world)
        return self._path(world)


# The scripted controller of each control concept, by the concept's name.
CONTROLLERS = {'orient': ScriptedOrient, 'lift': ScriptedLift, 'stack': ScriptedStack}
