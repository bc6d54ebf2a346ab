"""Finger 2 tucked in where the cube stands near the prism: the servo, what the learned concepts see, the
network option, and an episode where the open finger lands on the cube."""

import types

import numpy as np
import pytest

from cnrl_suite import concepts
from cnrl_suite import finger_tuck
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import transforms
from tasks import orient
from tasks.shared import constants
from tasks.shared import world as world_module


def _world(finger_2=0.5, cube_xy=(-0.05, 0.0), prism_xy=(0.1, 0.0)):
    """A world state of zeros but for the props' places and the joints."""
    sizes = world_module.WORLD_STATE_SIZES
    state = world_module.WorldState(**{name: np.zeros(size) for name, size in sizes.items()})
    joint_pos = np.arange(9) * 0.1
    joint_pos[finger_tuck.FINGER_2] = finger_2
    return state._replace(joint_pos=joint_pos, joint_vel=np.full(9, 0.3),
                          prism_pos=np.array([*prism_xy, 0.015]), cube_pos=np.array([*cube_xy, 0.025]))


class _Seen:
    """Orient's state transform, keeping every world it is given."""

    def __init__(self):
        self.worlds = []
        state = transforms.concept_state(orient.OrientConcept())
        self.transform = transforms.Transformation('seen', self._call, state.input_spec, state.output_spec)
        self._size = state.output_spec.shape[0]

    def _call(self, world, context):
        self.worlds.append(world)
        return np.zeros(self._size)


def _orient_node(kind):
    seen = _Seen()
    node = concepts.ControlConcept(orient.OrientConcept(), policy=lambda state: np.full(6, 0.2),
                                   state_transform=seen.transform, kind=kind)
    return finger_tuck.FingerTuckingConcept(node), seen


def test_the_cube_is_near_within_the_distance_on_the_table():
    config = finger_tuck.TuckConfig()
    assert config.cube_distance == 0.16
    assert finger_tuck.cube_near(_world(cube_xy=(-0.059, 0.0)), config)  # 15.9 cm.
    assert not finger_tuck.cube_near(_world(cube_xy=(-0.061, 0.0)), config)  # 16.1 cm.


def test_near_the_cube_finger_2_is_servoed_to_the_tuck_angle_and_the_rest_is_the_concept_s():
    node, _ = _orient_node('scripted')
    own = orient.OrientConcept().joint_velocities(np.full(6, 0.2))
    near = node.act(_world(finger_2=0.5), {})
    expected = own.copy()
    expected[finger_tuck.FINGER_2] = 10.0 * (0.8 - 0.5)
    np.testing.assert_allclose(near, expected)
    # Far from the cube the concept's own command: finger 2 gets none.
    np.testing.assert_array_equal(node.act(_world(finger_2=0.5, cube_xy=(-0.1, 0.1)), {}), own)
    # The command is capped at the finger actuators' limit.
    assert node.act(_world(finger_2=0.15), {})[finger_tuck.FINGER_2] == constants.FINGER_VELOCITY_LIMIT


def test_a_learned_concept_sees_finger_2_open_and_at_rest_and_a_scripted_one_as_it_is():
    world = _world(finger_2=0.8)
    learned, seen = _orient_node('learned')
    learned.act(world, {})
    shown = seen.worlds[-1]
    expected_pos = world.joint_pos.copy()
    expected_pos[finger_tuck.FINGER_2] = 0.15
    expected_vel = world.joint_vel.copy()
    expected_vel[finger_tuck.FINGER_2] = 0.0
    np.testing.assert_array_equal(shown.joint_pos, expected_pos)
    np.testing.assert_array_equal(shown.joint_vel, expected_vel)
    assert world.joint_pos[finger_tuck.FINGER_2] == 0.8  # The world itself is left as it was.
    scripted, seen = _orient_node('scripted')
    scripted.act(world, {})
    assert seen.worlds[-1] is world


def test_a_concept_that_commands_finger_2_cannot_be_tucked():
    node = types.SimpleNamespace(name='three_finger_grasp',
                                 definition=types.SimpleNamespace(controlled_joints=(0, 7)))
    with pytest.raises(ValueError, match='three_finger_grasp commands finger 2 itself; it cannot be tucked'):
        finger_tuck.FingerTuckingConcept(node)


@pytest.mark.parametrize('field, value, message', [
    ('angle', 1.5, 'angle'), ('angle', 0.1, 'angle'), ('cube_distance', 0.0, 'cube_distance'),
    ('gain', -1.0, 'gain')])
def test_a_tuck_config_out_of_bounds_is_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        finger_tuck.TuckConfig(**{field: value})


@pytest.mark.parametrize('name', library.NETWORKS)
def test_told_to_tuck_the_network_s_staging_1_orient_and_lift_tuck_and_no_other(name):
    tucked = library.build(name, 'scripted', finger_2='tucked', recovery=True)
    plain = library.build(name, 'scripted', recovery=True)
    assert library.TUCKING_CONCEPTS == ('staging_1', 'orient', 'lift')
    for node_name, node in tucked.nodes.items():
        assert isinstance(node, finger_tuck.FingerTuckingConcept) == (node_name in library.TUCKING_CONCEPTS)
        assert not isinstance(plain[node_name], finger_tuck.FingerTuckingConcept)
        assert type(node.policy) is type(plain[node_name].policy)  # noqa: E721 -- the very kind of policy.


def test_an_unknown_finger_2_position_is_named():
    with pytest.raises(ValueError, match="unknown finger 2 position 'closed'; valid positions are open, tucked"):
        library.build('multilevel', 'scripted', finger_2='closed')


class _CubeTouches:
    """Logger counting steps of Staging-1, Orient and Lift where the hand touches the cube."""

    def __init__(self):
        self.steps = 0

    def write(self, event):
        if (event['kind'] == 'step' and event['record'].path[-1] in library.TUCKING_CONCEPTS
                and event['world'].contacts[world_module.CONTACT_CUBE_HAND]):
            self.steps += 1


def test_tucked_finger_2_keeps_off_the_cube_that_the_open_one_lands_on():
    # Episode 688 at seed 24000, the cube 12.4 cm from the prism: open, finger 2's tip rests on the cube
    # from Orient on and Lift closes the fingers above the prism; tucked, the hand never touches the cube
    # on its way to the prism and the first Lift lifts it.
    touches, first_lift = {}, {}
    for finger_2 in library.FINGER_2_POSITIONS:
        network = library.build('multilevel', 'learned', grip='firm', recovery=True, finger_2=finger_2)
        loop = hierarchy.loop_at_episode(network, 24000, 688)
        loop.logger = counter = _CubeTouches()
        loop.run_episode()
        touches[finger_2] = counter.steps
        first_lift[finger_2] = next(t.reason.value for t in loop.last_terminations if t.concept == 'lift')
    assert touches['open'] > 20 and touches['tucked'] == 0, touches
    assert first_lift == {'open': 'grasp_missed', 'tucked': 'success'}, first_lift
