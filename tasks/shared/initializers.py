"""Randomized start states: prop placement, arm poses by inverse kinematics, joint noise."""

import logging
import math

from absl import logging as absl_logging
from dm_control import composer
from dm_control.entities.manipulators import base as manipulator_base
from dm_control.utils import inverse_kinematics
import mujoco
import numpy as np

from tasks.shared import constants

_IK_TOLERANCE = 1e-6  # Residual of dm_control's IK below which a pose counts as reached.
_IK_MAX_STEPS = 100
SETTLE_STEPS = 10  # Physics steps that let contacts and the commanded fingers settle at a reset.


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by `yaw` about the world z axis."""
    return np.array([math.cos(yaw / 2), 0., 0., math.sin(yaw / 2)])


def pinch_down_quat(yaw: float) -> np.ndarray:
    """Orientation of the pinch frame pointing down, its finger line along the world axis at `yaw` + 90 deg.

    With yaw 0 the pinch frame's x (the thumb's closing direction) is world +y, which is the axis the
    fingers close along on a prism of yaw 0; so a grasp of a prism of yaw psi uses `pinch_down_quat(psi)`.
    """
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, yaw_quat(yaw), np.asarray(manipulator_base.DOWN_QUATERNION))
    return quat


def tilted(quat: np.ndarray, random_state, max_angle: float) -> np.ndarray:
    """`quat` tilted by up to `max_angle` radians (uniform) about a random horizontal world axis."""
    heading = random_state.uniform(0, 2 * math.pi)
    tilt = np.empty(4)
    mujoco.mju_axisAngle2Quat(tilt, np.array([math.cos(heading), math.sin(heading), 0.]),
                              random_state.uniform(0, max_angle))
    result = np.empty(4)
    mujoco.mju_mulQuat(result, tilt, quat)
    return result


class _SolveWarningFilter(logging.Filter):
    """Drops dm_control's "Failed to converge" IK warning while `active` (inside `ArmPoser`'s solves).

    A filter on absl's logger, switched by a flag, costs nothing per solve; changing absl's verbosity
    around each solve went through its flags and took about a tenth of a reset.
    """

    def __init__(self):
        super().__init__()
        self.active = False

    def filter(self, record):
        return not (self.active and record.levelno == logging.WARNING
                    and str(record.msg).startswith('Failed to converge'))


_IK_WARNING_FILTER = _SolveWarningFilter()
absl_logging.get_absl_logger().addFilter(_IK_WARNING_FILTER)


class ArmPoser:
    """Solves arm poses with dm_control's IK on a scratch copy of the physics.

    `qpos_from_site_pose` copies the physics on every call unless asked to work in place; keeping one
    scratch copy that shares the model makes a solve cost only its iterations.
    """

    def __init__(self, world):
        self._world = world
        self._scratch = None

    def solve(self, physics, pinch_pos, pinch_quat, start_qpos=None, num_joints=None,
              require_success=True) -> np.ndarray:
        """Six arm joint angles that put the pinch site at `pinch_pos` with orientation `pinch_quat`.

        Args:
          physics: the physics whose state (props, fingers) the solve starts from.
          pinch_pos, pinch_quat: the target; `pinch_quat` None leaves the orientation free.
          start_qpos: six arm joint angles to start from; the home pose by default.
          num_joints: solve with only the first `num_joints` arm joints (Lift moves joints 1-3); the
            others keep their `start_qpos` angles.
          require_success: raise `EpisodeInitializationError` (so composer redraws the start) if the
            solve does not converge; controllers pass False and servo towards the best pose found.
        """
        arm_qpos, converged, error = self.solve_with_error(physics, pinch_pos, pinch_quat, start_qpos,
                                                           num_joints)
        if require_success and not converged:
            raise composer.EpisodeInitializationError(
                f'IK did not reach pinch position {np.round(pinch_pos, 3)} (error {error:.2g})')
        return arm_qpos

    def solve_with_error(self, physics, pinch_pos, pinch_quat, start_qpos=None, num_joints=None):
        """(six arm joint angles, whether the solve converged, its residual): `solve` without raising.

        dm_control logs a warning when a solve does not converge; every caller gets that answer back and
        acts on it (a start drawn again, a controller servoing towards the closest pose), so the warning
        is silenced for the call.
        """
        if self._scratch is None:
            self._scratch = physics.copy(share_model=True)
        scratch = self._scratch
        indices = self._world.indices
        scratch.data.qpos[:] = physics.data.qpos
        scratch.data.qpos[indices['qpos'][:constants.NUM_ARM_JOINTS]] = (
            constants.HOME_ARM_QPOS if start_qpos is None else start_qpos)
        joint_names = self._world.joint_names[:num_joints]
        _IK_WARNING_FILTER.active = True
        try:
            result = inverse_kinematics.qpos_from_site_pose(
                scratch, self._world.hand.pinch_site.full_identifier, target_pos=pinch_pos,
                target_quat=pinch_quat, joint_names=joint_names, tol=_IK_TOLERANCE,
                max_steps=_IK_MAX_STEPS, inplace=True)
        finally:
            _IK_WARNING_FILTER.active = False
        arm_qpos = result.qpos[indices['qpos'][:constants.NUM_ARM_JOINTS]].copy()
        return arm_qpos, bool(result.success), float(result.err_norm)


def uniform_in_ball(random_state, radius: float) -> np.ndarray:
    """A point drawn uniformly from the ball of `radius` about the origin: a working area."""
    direction = random_state.normal(size=3)
    direction /= np.linalg.norm(direction)
    return direction * radius * random_state.uniform() ** (1. / 3.)


def sample_prop_poses(random_state, prism_xy=constants.PRISM_NOMINAL_XY, cube_xy=constants.CUBE_NOMINAL_XY):
    """Prism and cube (x, y, yaw), each within +-10 cm and +-1 rad of nominal, redrawn if too close."""
    while True:
        prism = np.append(prism_xy + random_state.uniform(-1, 1, 2) * constants.PLACEMENT_RANGE,
                          random_state.uniform(-1, 1) * constants.YAW_RANGE)
        cube = np.append(cube_xy + random_state.uniform(-1, 1, 2) * constants.PLACEMENT_RANGE,
                         random_state.uniform(-1, 1) * constants.YAW_RANGE)
        if np.linalg.norm(prism[:2] - cube[:2]) >= constants.MIN_PROP_SEPARATION:
            return prism, cube


def set_free_body(physics, qpos_address: int, qvel_address: int, pos, quat):
    """Puts a free body at rest at `pos` with orientation `quat`."""
    physics.data.qpos[qpos_address:qpos_address + 3] = pos
    physics.data.qpos[qpos_address + 3:qpos_address + 7] = quat
    physics.data.qvel[qvel_address:qvel_address + 6] = 0.


def place_props_on_table(physics, world, prism_pose, cube_pose):
    """Rests the prism and the cube on the table at their (x, y, yaw) poses."""
    indices = world.indices
    set_free_body(physics, indices['prism_qpos'], indices['prism_qvel'],
                  [prism_pose[0], prism_pose[1], constants.PRISM_HALF_SIZE[2]], yaw_quat(prism_pose[2]))
    set_free_body(physics, indices['cube_qpos'], indices['cube_qvel'],
                  [cube_pose[0], cube_pose[1], constants.CUBE_HALF_SIZE], yaw_quat(cube_pose[2]))


def set_arm(physics, world, arm_qpos, finger_qpos, random_state, noise=True):
    """Sets the arm's joints, with the paper's small random variation if `noise`, and the fingers.

    Starts that must land in a tolerance (Lift's in Orient's success set, Stack's held prism) draw their
    variation in the IK target instead: 0.02 rad at the shoulder moves the pinch point about 1.5 cm.
    """
    indices = world.indices
    arm = indices['qpos'][:constants.NUM_ARM_JOINTS]
    physics.data.qpos[arm] = arm_qpos
    if noise:
        physics.data.qpos[arm] += random_state.normal(0, constants.JOINT_POSITION_NOISE, len(arm))
    physics.data.qpos[indices['qpos'][constants.NUM_ARM_JOINTS:]] = finger_qpos
    physics.data.qvel[indices['qvel']] = 0.


def place_hand(physics, world, poser, random_state, pinch_pos, yaw, finger_qpos, hold_velocities,
               joint_noise=False, pinch_quat=None, joint_speed=constants.JOINT_VELOCITY_NOISE):
    """Puts the hand by IK at `pinch_pos` pointing down at `yaw` (or oriented `pinch_quat`), lets the
    start settle with `hold_velocities` commanded, then gives the arm joints random velocities."""
    pinch_quat = pinch_down_quat(yaw) if pinch_quat is None else pinch_quat
    arm_qpos = poser.solve(physics, pinch_pos, pinch_quat)
    set_arm(physics, world, arm_qpos, finger_qpos, random_state, noise=joint_noise)
    settle(physics, world, hold_velocities, num_steps=SETTLE_STEPS)
    add_joint_velocity_noise(physics, world, random_state, joint_speed)


def add_joint_velocity_noise(physics, world, random_state, std=constants.JOINT_VELOCITY_NOISE):
    """Random initial angular velocities of the arm joints: by default the paper's small ones."""
    arm = world.indices['qvel'][:constants.NUM_ARM_JOINTS]
    physics.data.qvel[arm] = random_state.normal(0, std, len(arm))


def settle(physics, world, joint_velocities, num_steps: int, pinned=None):
    """Steps the physics with `joint_velocities` commanded, optionally holding a free body in place.

    Args:
      pinned: optional (qpos_address, qvel_address, pos, quat) of a free body kept still while the
        fingers close on it, so that a grasp forms without the body falling first.
    """
    model, data = physics.model.ptr, physics.data.ptr
    physics.data.ctrl[world.indices['ctrl']] = joint_velocities
    # mj_step begins with a forward pass of the state set by hand (unlike dm_control's legacy step,
    # which finishes a step that mj_step1 began).
    if pinned is None:
        mujoco.mj_step(model, data, num_steps)
        return
    for _ in range(num_steps):
        mujoco.mj_step(model, data)
        set_free_body(physics, *pinned)
    mujoco.mj_forward(model, data)


def set_props_apart_by_default(physics, world):
    """Makes the props' default pose (their qpos0) rest apart at their nominal places.

    Every reset starts with `mj_resetData` and a forward pass at qpos0; with both props at the origin,
    inside each other, that pass solves deep contacts before the start state is even drawn. Only the
    free joints' qpos0 may change: a hinge's qpos0 is the zero its angle is measured from.
    """
    indices = world.indices
    qpos0 = physics.model.qpos0
    for address, xy, z in ((indices['prism_qpos'], constants.PRISM_NOMINAL_XY, constants.PRISM_HALF_SIZE[2]),
                           (indices['cube_qpos'], constants.CUBE_NOMINAL_XY, constants.CUBE_HALF_SIZE)):
        qpos0[address:address + 3] = [xy[0], xy[1], z]
        qpos0[address + 3:address + 7] = [1., 0., 0., 0.]
