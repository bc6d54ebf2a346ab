"""The finger line's orientation measures, at constructed lines and frames."""

import mujoco
import numpy as np
import pytest

from tasks import orient
from tasks.shared import geometry
from tests.tasks import helpers

_IDENTITY = np.eye(3).reshape(-1)
_Y, _XY = (1,), (0, 1)


def _line(heading_deg, pitch_deg=0.0):
    heading, pitch = np.radians(heading_deg), np.radians(pitch_deg)
    return np.array([np.cos(heading) * np.cos(pitch), np.sin(heading) * np.cos(pitch), np.sin(pitch)])


@pytest.mark.parametrize('heading, pitch, axes, expected', [
    (90, 0, _Y, (0, 0)),
    (80, 0, _Y, (10, 0)),       # Turn +10 degrees about z to reach y.
    (100, 0, _Y, (-10, 0)),
    (-80, 0, _Y, (-10, 0)),     # The same undirected line as 100 degrees.
    (80, 10, _Y, (10, 10)),
    (-100, 10, _Y, (10, -10)),  # The same line as 80 degrees pointing down: taken along +y, it dips.
    (0, 0, _Y, (90, 0)),        # Across the only axis; -90 reads as +90.
    (0, 0, _XY, (0, 0)),
    (60, 0, _XY, (30, 0)),      # Nearer y than x.
    (30, 0, _XY, (-30, 0)),
])
def test_signed_line_orientation(heading, pitch, axes, expected):
    np.testing.assert_allclose(geometry.signed_line_orientation(_line(heading, pitch), _IDENTITY, axes),
                               expected, atol=1e-9)


def test_signed_line_orientation_is_measured_in_the_frame():
    turned = np.array([[0., -1., 0.], [1., 0., 0.], [0., 0., 1.]]).reshape(-1)  # Frame x = world y.
    np.testing.assert_allclose(geometry.signed_line_orientation(_line(100), turned, _Y), (80, 0),
                               atol=1e-9)  # The line is at 10 degrees in the frame: 80 to its y.


def test_orient_signed_finger_line_is_an_option_that_matches_theta_xy():
    pinch_xmat = np.array([[np.cos(0.3), -np.sin(0.3), 0.], [np.sin(0.3), np.cos(0.3), 0.],
                           [0., 0., 1.]]).reshape(-1)  # Finger line (pinch x) at 0.3 rad from world x.
    world = helpers.synthetic_world(pinch_xmat=pinch_xmat)
    assert 'finger_line_yaw_pitch' not in orient.OrientConcept().features(world, {})
    concept = orient.OrientConcept(orient.OrientConfig(signed_finger_line=True))
    features = concept.features(world, {})
    assert list(features) == list(concept.feature_sizes())
    _, theta_xy, _ = concept.errors(world)
    np.testing.assert_allclose(features['finger_line_yaw_pitch'] * 90, (90 - np.degrees(0.3), 0),
                               atol=1e-9)
    assert theta_xy == pytest.approx(90 - np.degrees(0.3))


def _yaw_quat(degrees):
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, np.array([0., 0., 1.]), np.radians(degrees))
    return quat


def _xmat(quat):
    xmat = np.empty(9)
    mujoco.mju_quat2Mat(xmat, quat)
    return xmat


@pytest.mark.parametrize('cube_yaw, heading, expected_yaw', [
    (0, 10, 0),      # Already nearest the cube's x axis: unchanged.
    (0, 80, 90),     # Nearest its y: described a quarter turn on.
    (0, -100, -90),  # The directed line at -100 degrees: a quarter turn back.
    (0, 170, 180),   # Against x: half a turn.
    (30, 100, 120),  # Measured in the cube's frame: the line is 70 degrees from its x.
    (30, 70, 30),    # 40 degrees from its x: unchanged.
])
def test_quarter_turn_nearest_line(cube_yaw, heading, expected_yaw):
    quat = _yaw_quat(cube_yaw)
    turned = geometry.quarter_turn_nearest_line(quat, _xmat(quat), _line(heading, pitch_deg=20))
    expected = _yaw_quat(expected_yaw)
    assert min(np.abs(turned - expected).max(), np.abs(turned + expected).max()) < 1e-12
