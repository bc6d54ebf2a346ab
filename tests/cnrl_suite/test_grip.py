"""The network's grip: Staging-2, Stack and Restack hold the lifted prism as Stack's task does, or at the fingers'
torque cap, their policies unchanged."""

import numpy as np
import pytest

from cnrl_suite import concepts
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import transforms
from tasks import lift
from tasks import orient
from tasks import stack
from tasks.shared import constants
from tasks.shared import geometry


def test_the_grip_replaces_only_the_finger_commands():
    action = np.linspace(-0.5, 0.5, 6)
    velocities = transforms.concept_action_with_grip(stack.StackConcept(), 0.1)(action)
    np.testing.assert_array_equal(velocities[:6], action)
    np.testing.assert_array_equal(velocities[6:], [0.1, 0.1, 0.1])


def test_a_concept_that_commands_its_fingers_keeps_them():
    with pytest.raises(ValueError, match='lift commands its fingers itself'):
        transforms.concept_action_with_grip(lift.LiftConcept(), 0.1)


def test_a_finger_command_beyond_the_actuators_is_refused():
    with pytest.raises(ValueError, match=r'finger_command must be within \+-5.0 rad/s, got 6.0'):
        transforms.concept_action_with_grip(stack.StackConcept(), 6.0)


@pytest.mark.parametrize('grip, command', [('firm', constants.FINGER_FULL_GRIP_COMMAND),
                                           ('moderate', stack.StackConfig().finger_close_command)])
@pytest.mark.parametrize('name', library.NETWORKS)
def test_the_holding_concepts_close_the_fingers_as_the_grip_says(name, grip, command):
    network = library.build(name, 'scripted', grip=grip, recovery=True)  # Restack holds it too.
    assert library.HOLDING_CONCEPTS == ('staging_2', 'stack', 'restack')
    for concept in library.HOLDING_CONCEPTS:
        velocities = network[concept].action_transform(np.zeros(6))
        np.testing.assert_array_equal(velocities[6:], [command] * 3, err_msg=concept)
    # Orient's open fingers are its own.
    np.testing.assert_array_equal(network['orient'].action_transform(np.zeros(6)),
                                  orient.OrientConcept().joint_velocities(np.zeros(6)))


def test_networks_hold_as_stack_was_trained_unless_told():
    network = library.build('multilevel', 'scripted')
    np.testing.assert_array_equal(network['stack'].action_transform(np.zeros(6))[6:],
                                  [stack.StackConfig().finger_close_command] * 3)


def test_the_moderate_grip_keeps_a_stack_s_own_trained_command():
    # A Stack trained with another finger command (its task config's override) holds as it was trained.
    definition = stack.StackConcept(stack.StackConfig(finger_close_command=0.08))
    node = concepts.ControlConcept(definition, policy=lambda state: np.zeros(6))
    library.hold_with([node], 'moderate')
    np.testing.assert_array_equal(node.action_transform(np.zeros(6))[6:], [0.08] * 3)
    library.hold_with([node], 'firm')
    np.testing.assert_array_equal(node.action_transform(np.zeros(6))[6:], [constants.FINGER_FULL_GRIP_COMMAND] * 3)


def test_an_unknown_grip_is_named():
    with pytest.raises(ValueError, match="unknown grip 'tight'; valid grips are moderate, firm"):
        library.build('multilevel', 'scripted', grip='tight')


class _StackStart:
    """Logger keeping the prism's tilt at Stack's first step."""

    def __init__(self):
        self.tilt = None

    def write(self, event):
        if event['kind'] == 'step' and event['record'].path[-1] == 'stack' and self.tilt is None:
            self.tilt = geometry.tilt_degrees(event['world'].prism_xmat)


def test_the_firm_grip_turns_a_prism_in_the_hand_less_and_stacks_it():
    # Episode 927 at seed 25000: held as Stack was trained, the prism has turned 14.1 degrees from level
    # in the hand by Stack's first step and Stack runs out of time; held firmly, 12.4 degrees, and it is
    # stacked.
    outcomes, tilts = {}, {}
    for grip in library.GRIPS:
        loop = hierarchy.loop_at_episode(library.build('multilevel', 'learned', grip=grip), 25000, 927)
        loop.logger = start = _StackStart()
        outcomes[grip] = loop.run_episode().outcome.value
        tilts[grip] = start.tilt
    assert outcomes == {'firm': 'success', 'moderate': 'time_limit'}, (outcomes, tilts)
    assert tilts['moderate'] > 13.5 and tilts['firm'] < tilts['moderate'] - 1.5, tilts
