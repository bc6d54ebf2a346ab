"""The scripted Orient and Lift taking over from a learned Orient that has not succeeded in time: when each
acts, what resets, the network option, and an episode the learned Orient alone runs out of."""

import numpy as np
import pytest

from cnrl_suite import concepts
from cnrl_suite import finger_tuck
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import takeover
from cnrl_suite import transforms
from tasks import lift
from tasks import orient
from tasks.shared import world as world_module


class _Controller:
    """A classical controller that returns one action and keeps the worlds it was reset with."""

    def __init__(self, action):
        self.action, self.resets = action, []

    def reset(self, world):
        self.resets.append(world)

    def __call__(self, world):
        return self.action


def _action(definition, value):
    return np.full(len(definition.controlled_joints), value)


def _pair(definition, learned_value=0.2, scripted_value=-0.3):
    learned = concepts.ControlConcept(definition, lambda state: _action(definition, learned_value),
                                      state_transform=transforms.world_passthrough(definition.name),
                                      kind='learned')
    controller = _Controller(_action(definition, scripted_value))
    scripted = concepts.ControlConcept(definition, controller,
                                       state_transform=transforms.world_passthrough(definition.name),
                                       kind='scripted')
    return learned, scripted, controller


def _world(step):
    sizes = world_module.WORLD_STATE_SIZES
    state = world_module.WorldState(**{name: np.zeros(size) for name, size in sizes.items()})
    return state._replace(prism_pos=np.array([0.1, 0.0, 0.015 + step]))


def _arm(node, world, context):
    """The velocities of the joints `node`'s policy commands."""
    return node.act(world, context)[list(node.definition.controlled_joints)]


def test_the_learned_orient_acts_for_its_patience_then_the_scripted_one_from_where_it_is():
    learned, scripted, controller = _pair(orient.OrientConcept())
    node = takeover.OrientTakenOver(learned, scripted, takeover.TakeoverConfig(patience=3))
    context = node.begin(_world(0))
    assert 'theta_xy_start' in context  # Orient's own context, for its terminals.
    for step in (1, 2, 3):
        np.testing.assert_array_equal(_arm(node, _world(step), context), _action(learned.definition, 0.2))
    assert controller.resets == [] and not node.last_taken_over
    for step in (4, 5):
        np.testing.assert_array_equal(_arm(node, _world(step), context), _action(learned.definition, -0.3))
    assert [w.prism_pos[2] for w in controller.resets] == [0.015 + 4]  # Planned once, at the takeover.
    assert node.last_taken_over
    context = node.begin(_world(6))
    assert not node.last_taken_over
    np.testing.assert_array_equal(_arm(node, _world(7), context), _action(learned.definition, 0.2))


def test_lift_is_scripted_after_a_taken_over_orient_only_and_not_in_the_next_episode():
    orient_node = takeover.OrientTakenOver(*_pair(orient.OrientConcept())[:2], takeover.TakeoverConfig(patience=1))
    learned, scripted, controller = _pair(lift.LiftConcept(), learned_value=0.1, scripted_value=-0.4)
    node = takeover.LiftAfterTakeover(learned, scripted, orient_node)
    context = node.begin(_world(0))
    np.testing.assert_array_equal(_arm(node, _world(1), context), _action(learned.definition, 0.1))
    orient_context = orient_node.begin(_world(2))
    orient_node.act(_world(3), orient_context)
    orient_node.act(_world(4), orient_context)  # Past its patience of 1: taken over.
    context = node.begin(_world(5))
    assert [w.prism_pos[2] for w in controller.resets] == [0.015 + 5]
    np.testing.assert_array_equal(_arm(node, _world(6), context), _action(learned.definition, -0.4))
    orient_node.begin_episode()
    np.testing.assert_array_equal(_arm(node, _world(8), node.begin(_world(7))), _action(learned.definition, 0.1))


def test_a_takeover_needs_a_learned_and_a_scripted_form_of_one_concept():
    learned, scripted, _ = _pair(orient.OrientConcept())
    with pytest.raises(ValueError, match="needs a learned concept and a scripted one, got scripted 'orient' "
                                         "and learned 'orient'"):
        takeover.OrientTakenOver(scripted, learned)
    with pytest.raises(ValueError, match="needs one concept twice, got 'orient' and 'lift'"):
        takeover.OrientTakenOver(learned, _pair(lift.LiftConcept())[1])


def test_a_patience_below_one_step_is_named():
    assert takeover.TakeoverConfig().patience == 20
    with pytest.raises(ValueError, match='patience'):
        takeover.TakeoverConfig(patience=0)


@pytest.mark.parametrize('name', library.NETWORKS)
def test_told_to_take_over_the_network_s_orient_and_lift_do_and_the_scripted_ones_tuck_as_told(name):
    network = library.build(name, 'learned', takeover='scripted', finger_2='tucked')
    assert isinstance(network['orient'], takeover.OrientTakenOver)
    assert isinstance(network['lift'], takeover.LiftAfterTakeover)
    for node_name in ('orient', 'lift'):
        node = network[node_name]
        assert node.kind == 'learned' and node.learned.kind == 'learned' and node.scripted.kind == 'scripted'
        assert isinstance(node.learned, finger_tuck.FingerTuckingConcept)
        assert isinstance(node.scripted, finger_tuck.FingerTuckingConcept)
    plain = library.build(name, 'learned')
    assert not isinstance(plain['orient'], takeover.OrientTakenOver)
    assert not isinstance(plain['lift'], takeover.LiftAfterTakeover)


def test_an_unknown_takeover_or_one_without_learned_concepts_is_named():
    with pytest.raises(ValueError, match="unknown takeover 'learned'; valid takeovers are none, scripted"):
        library.build('multilevel', 'learned', takeover='learned')
    with pytest.raises(ValueError, match="needs the learned Orient and Lift; this network has a scripted "
                                         "orient and a scripted lift"):
        library.build('multilevel', 'scripted', takeover='scripted')


def test_the_scripted_orient_and_lift_win_an_episode_the_learned_orient_runs_out_of():
    # Episode 127 at seed 43000: the learned Orient hovers 1-3 cm off its goal for 50 steps twice over and
    # the episode runs out; taken over at step 21 of the first, Orient and Lift succeed and so does the episode.
    ends = {}
    for choice in library.TAKEOVERS:
        network = library.build('multilevel', 'learned', grip='firm', recovery=True, finger_2='tucked',
                                takeover=choice)
        loop = hierarchy.loop_at_episode(network, 43000, 127)
        summary = loop.run_episode()
        ends[choice] = (summary.success, [(t.concept, t.reason.value) for t in loop.last_terminations
                                          if t.concept in ('orient', 'lift')][:2])
    assert ends['none'] == (False, [('orient', 'time_limit'), ('orient', 'time_limit')]), ends
    assert ends['scripted'] == (True, [('orient', 'success'), ('lift', 'success')]), ends
    assert network['orient'].last_taken_over
    loop.reset()
    assert not network['orient'].last_taken_over  # Each episode begins with the learned concepts.
