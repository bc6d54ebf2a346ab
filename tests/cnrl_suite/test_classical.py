"""The classical concepts' IK: stalled solves, Staging-2 aiming again when the prism shifts, and the
scripted Lift's deep grasp."""

import numpy as np
import pytest

from cnrl_suite import kinematics
from cnrl_suite import scripted
import tasks
from tasks import lift
from tasks.shared import constants
from tasks.shared import initializers
from tests.tasks import helpers

# A Staging-2 carry of the two-level network (seed 2000) whose first waypoint dm_control's IK could not
# reach from the arm's joints: it stalls 9.5 cm short (its residual, position and orientation).
_STALLED_JOINTS = np.array([4.511478986057171, 3.777659317533639, 0.6959075354899358, 6.844115376630509,
                            0.06610298624074848, 1.8278851834712178, 1.1809072102515898,
                            0.15009864544636053, 1.1769714761511496])
_STALLED_TARGET = np.array([0.00680253286002888, 0.10508662517507698, 0.12710648359750154])
_STALLED_YAW = 1.0508235816162408


def _pinch_at(solver, arm_qpos):
    physics = solver.physics
    physics.data.qpos[solver.world.indices['qpos'][:constants.NUM_ARM_JOINTS]] = arm_qpos
    physics.forward()
    return solver.world.snapshot(physics).pinch_pos


def test_a_stalled_ik_solve_is_solved_again_from_home():
    solver = kinematics.Kinematics()
    world = helpers.synthetic_world(joint_pos=_STALLED_JOINTS)
    quat = initializers.pinch_down_quat(_STALLED_YAW)
    solver.physics.data.qpos[solver.world.indices['qpos']] = _STALLED_JOINTS
    _, converged, error = solver._poser.solve_with_error(  # pylint: disable=protected-access
        solver.physics, _STALLED_TARGET, quat, _STALLED_JOINTS[:6])
    assert not converged and error > 0.05  # The stall this guards against.
    arm_qpos = solver.solve(world, _STALLED_TARGET, _STALLED_YAW)
    assert solver.retries == 1
    np.testing.assert_allclose(_pinch_at(solver, arm_qpos), _STALLED_TARGET, atol=1e-4)


def _staging_2_world(joints, prism_shift):
    """The prism held 3 cm below the pinch point, right above the Staging-2 point, with the cube's top
    6 cm up so that the carry's lift, crossing and final points coincide."""
    target = np.array([0.0, 0.1, 0.11])  # Prism bottom at the Staging-2 point: 5 cm above the cube top.
    pinch = target + np.array([0.0, 0.0, 0.03])
    return helpers.synthetic_world(joint_pos=joints, pinch_pos=pinch, prism_pos=pinch,
                                   prism_bottom_pos=target + prism_shift,
                                   cube_top_pos=target - np.array([0.0, 0.0, 0.05]))


def test_staging_2_aims_again_when_the_prism_has_shifted_in_the_grip():
    start = _staging_2_world(np.concatenate([constants.HOME_ARM_QPOS, np.zeros(3)]), np.zeros(3))
    arrived = kinematics.shared_kinematics().solve(start, start.pinch_pos, kinematics.pinch_yaw(start))
    joints = np.concatenate([arrived, np.zeros(3)])
    for shift, expect_motion in ((np.zeros(3), False), (np.array([0.03, 0.0, 0.0]), True)):
        controller = scripted.Staging2Controller()
        controller.reset(start)
        world = _staging_2_world(joints, shift)
        controller(world)  # Passes the coinciding waypoints.
        command = controller(world)
        # At the last waypoint, settled: held at the point it aimed for, or, the prism 3 cm off the
        # Staging-2 point, aiming the pinch point 3 cm the other way.
        assert np.any(np.abs(command) > 0.05) == expect_motion, (shift, command)


def _lifted_grasp_depth(seed, controller):
    """Runs `controller` through one episode of the Lift task; its outcome and the grasp's depth then."""
    environment = tasks.load('lift', seed=seed)
    timestep = environment.reset()
    controller.reset(environment.task.world_state)
    while not timestep.last():
        timestep = environment.step(controller(environment.task.world_state))
    depth = lift.LiftConcept().grasp_depth(environment.task.world_state)
    environment.close()
    return environment.task.outcome, depth


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_the_scripted_lift_holds_the_prism_by_its_centre_not_its_top_edge(seed):
    # Closed where Orient leaves the hand (1.5 cm above the prism's centre), the fingers hold the
    # prism 1.4-1.6 cm out of the hand; lowered first, within half a centimetre of its centre.
    outcome, depth = _lifted_grasp_depth(seed, scripted.ScriptedLift())
    assert outcome is tasks.Outcome.SUCCESS and abs(depth) < 0.005, (outcome, depth)
    outcome, depth = _lifted_grasp_depth(seed, scripted.ScriptedLift(grasp_height=0.015))
    assert outcome is tasks.Outcome.SUCCESS and depth > 0.012, (outcome, depth)
