"""Constants shared by every task: timing, workspace geometry and the arm's limits."""

import numpy as np

CONTROL_TIMESTEP = 0.05  # Interval between agent actions, in seconds (the paper's 20 Hz).
PHYSICS_TIMESTEP = 0.005  # Set in assets/arena.xml; 10 physics steps per control step.
SUBTASK_STEP_LIMIT = 50  # Orient, Lift and Stack episodes, in control steps (paper, Section 5.3).
FULL_TASK_STEP_LIMIT = 150  # Grasp-and-Stack episodes, in control steps.

ARM_BASE_POSITION = (0., 0.4, 0.)  # Where the JACO base stands on the table, in metres.
# A home pose from which IK converges (joint 2's range is [0.82, 5.46], so all-zero fails).
HOME_ARM_QPOS = np.array([4.596, 3.616, 1.342, 6.012, 1.014, 1.184])

PRISM_NOMINAL_XY = np.array([0.1, 0.0])  # Centre of the prism's placement area, in metres.
CUBE_NOMINAL_XY = np.array([-0.1, 0.0])  # Centre of the cube's placement area, in metres.
PLACEMENT_RANGE = 0.1  # Props' x and y vary by +-10 cm about nominal (paper, Section 5.3).
YAW_RANGE = 1.0  # Props' yaw varies by +-1 rad (paper, Section 5.3).
MIN_PROP_SEPARATION = 0.12  # Centre distance below which placements are redrawn, in metres.

PRISM_HALF_SIZE = np.array([0.04, 0.015, 0.015])  # Matches assets/prism.xml.
CUBE_HALF_SIZE = 0.025  # Matches assets/cube.xml.

JOINT_POSITION_NOISE = 0.02  # Std of the start joint angles' random variation, in rad.
JOINT_VELOCITY_NOISE = 0.02  # Std of the start joint velocities, in rad/s.

# Actuator command ranges, in rad/s (dm_control's kinova entities).
ARM_VELOCITY_LIMITS = np.deg2rad([36., 36., 36., 48., 48., 48.])
FINGER_VELOCITY_LIMIT = 5.0
# The finger command at which a closed finger's stall torque reaches the actuators' 1 N m cap (kv 10):
# the firmest grip the hand has.
FINGER_FULL_GRIP_COMMAND = 0.1
NUM_ARM_JOINTS = 6
NUM_FINGERS = 3
NUM_JOINTS = NUM_ARM_JOINTS + NUM_FINGERS  # The paper's nine target joint velocities.

FINGER_RANGE = (0.15, 1.35)  # Finger joint range, in rad; 0.15 is fully open.
FINGERS_OPEN_QPOS = np.full(NUM_FINGERS, FINGER_RANGE[0])
