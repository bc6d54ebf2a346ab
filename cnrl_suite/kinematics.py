"""IK kinematics for the classical concepts: one scratch physics, solved in place, and joint servos.

dm_control's solver copies the physics on every call (about 3 ms); solving in place on a scratch copy
shared by the process, and only when a stage begins, keeps IK out of the per-step cost. Controllers then
servo the joints there: `clip(gain * wrap(q_target - q))`.
"""

import functools
import math

from dm_control import mjcf
import numpy as np

from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import initializers
from tasks.shared import world as world_module

ARM = slice(0, constants.NUM_ARM_JOINTS)
SERVO_GAIN = 10.0  # Joint P-gain, 1/s: a 20 cm move settles in about 15 control steps at 20 Hz.


class Kinematics:
    """A scratch physics of the JACO world for IK: its props do not matter, only the arm's joints."""

    def __init__(self):
        self.world = world_module.World()
        self.physics = mjcf.Physics.from_mjcf_model(self.world.arena.mjcf_model)
        self.world.bind(self.physics)
        self._poser = initializers.ArmPoser(self.world)
        self.solves = 0  # How many IK solves this process has done (evaluations report it per episode).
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
        start = world.joint_pos[ARM] if start is None else np.asarray(start)
        self.physics.data.qpos[self.world.indices['qpos']] = world.joint_pos
        pinch_pos = np.asarray(pinch_pos)
        # An unreachable target is normal here: the controller servos towards the closest pose.
        qpos, converged, error = self._poser.solve_with_error(self.physics, pinch_pos, quat, start,
                                                              num_joints)
        if converged:
            return qpos
        self.retries += 1
        home = start.copy()
        home[:num_joints] = constants.HOME_ARM_QPOS[:num_joints]
        retry, _, retry_error = self._poser.solve_with_error(self.physics, pinch_pos, quat, home, num_joints)
        return retry if retry_error < error else qpos


@functools.lru_cache(maxsize=1)
def shared_kinematics() -> Kinematics:
    return Kinematics()


def wrap(angle):
    """Angles to (-pi, pi]: joints 1, 4, 5 and 6 have no limits, so errors must take the short way."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def servo(q_target, q, joints=ARM, gain=SERVO_GAIN):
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
