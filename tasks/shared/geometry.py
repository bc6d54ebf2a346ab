"""Angles and distances the concepts' rewards and terminals are written in."""

import math

import mujoco
import numpy as np

_AXIS_INDEX = {'x': 0, 'y': 1, 'z': 2}


def axis_indices(axes) -> tuple:
    """Maps axis names such as ('x', 'y') to column indices, rejecting unknown names."""
    unknown = [a for a in axes if a not in ('x', 'y')]
    if not axes or unknown:
        raise ValueError(f'`grasp_axes` must be a non-empty subset of ("x", "y"): got {axes!r}')
    return tuple(_AXIS_INDEX[a] for a in axes)


def finger_line(pinch_xmat: np.ndarray) -> np.ndarray:
    """Unit vector of the line through the opposed fingers: the pinch frame's x axis.

    The thumb closes towards finger 3 along this axis whatever the fingers' angles; the line between the
    two fingertips themselves turns about 11 degrees away from it as the fingers open, which would make
    an aligned open hand look misaligned.
    """
    return pinch_xmat[0::3]


def line_axis_angles(line: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    """Angles in degrees, each in [0, 90], between an undirected line and a frame's x, y and z axes.

    Args:
      line: (3,) unit vector in the world frame.
      xmat: (9,) the frame's rotation matrix, row-major, whose columns are its axes.
    """
    cosines = np.abs(line @ xmat.reshape(3, 3))
    return np.degrees(np.arccos(np.minimum(cosines, 1.0)))


def signed_line_orientation(line: np.ndarray, xmat: np.ndarray, axes: tuple) -> np.ndarray:
    """(yaw, pitch) in degrees of an undirected line against the nearest allowed axis of a frame.

    yaw is the signed turn about the frame's z axis that would bring the line's projection onto that
    axis, in (-90, 90] with one allowed axis and (-45, 45] with x and y; pitch is the signed elevation
    of the line (taken pointing along the axis) out of the frame's xy plane. Unlike
    `line_axis_angles`, the signs say which way to turn.

    Args:
      line: (3,) unit vector in the world frame.
      xmat: (9,) the frame's rotation matrix, row-major, whose columns are its axes.
      axes: allowed axis indices (0 for x, 1 for y), as `axis_indices` gives them.
    """
    local = line @ xmat.reshape(3, 3)
    heading = np.degrees(np.arctan2(local[1], local[0]))
    # The undirected line repeats every 180 degrees; the nearest allowed axis sets the yaw.
    yaw, axis = min((((a * 90.0 - heading + 90.0) % 180.0 - 90.0, a) for a in axes),
                    key=lambda turn: abs(turn[0]))
    if yaw == -90.0:
        yaw = 90.0
    # Taken along the axis's positive direction, the line's elevation has a sign.
    along = 1.0 if np.cos(np.radians(heading + yaw - axis * 90.0)) > 0 else -1.0
    pitch = np.degrees(np.arcsin(np.clip(along * local[2], -1.0, 1.0)))
    return np.array([yaw, pitch])


def alignment_error(angles: np.ndarray, axes: tuple) -> tuple:
    """The paper's angular errors of the finger line, (theta_xy, theta_z), in degrees.

    theta_xy is the angle to the nearest allowed axis of the frame (what a success tolerance compares);
    theta_z is the line's elevation out of the frame's xy plane, 0 when the line lies flat in it. The
    appendix's theta_z, "the angle to the z axis ranging from 0 to 90", would be 90 at a perfect grasp;
    its elevation complement is what makes r_theta peak there, so that is what we use.
    """
    theta_xy = min(angles[i] for i in axes)
    theta_z = 90.0 - angles[2]
    return theta_xy, theta_z


def quarter_turn_nearest_line(quat: np.ndarray, xmat: np.ndarray, line: np.ndarray) -> np.ndarray:
    """The orientation `quat` (frame `xmat`) of a body that looks the same after a quarter turn about its z
    axis (the cube), turned by the quarter turns that bring its x axis nearest `line`'s direction, so
    that `line` lies within 45 degrees of it in the body's xy plane."""
    local = line @ xmat.reshape(3, 3)
    turns = round(math.atan2(local[1], local[0]) / (math.pi / 2))
    if turns % 4 == 0:
        return np.array(quat, dtype=float)
    turn, turned = np.empty(4), np.empty(4)
    mujoco.mju_axisAngle2Quat(turn, np.array([0., 0., 1.]), turns * math.pi / 2)
    mujoco.mju_mulQuat(turned, np.asarray(quat, dtype=float), turn)
    return turned


def tilt_degrees(xmat: np.ndarray) -> float:
    """Angle in degrees between a body's z axis and the world's z axis."""
    return math.degrees(math.acos(min(1.0, abs(xmat[8]))))


def distance(a: np.ndarray, b: np.ndarray) -> float:
    d = a - b
    return math.sqrt(d @ d)

