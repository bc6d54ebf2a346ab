"""Restack, the network's way back from a prism Stack set down on the cube off its centre: its region,
Stack ending where it stalls, the rule that chooses it, and the prism stacked again in the full task."""

import types

import numpy as np
import pytest

from cnrl_suite import evaluation
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import recovery
import tasks
from tasks import stack
from tasks.shared import concept as concept_module
from tasks.shared import constants
from tasks.shared import world as world_module
from tests.tasks import helpers

_CUBE_TOP = np.array([-0.1, 0.0, 2 * constants.CUBE_HALF_SIZE])
_PINCHED = (world_module.CONTACT_PRISM_HAND, world_module.CONTACT_PRISM_THUMB, world_module.CONTACT_PRISM_FINGER_3)
_RESTING = (world_module.CONTACT_PRISM_CUBE,) + _PINCHED


def _contacts(which):
    flags = np.zeros(6)
    flags[list(which)] = 1.0
    return flags


def _world(off_centre=0.015, contacts=_RESTING, hand_offset=(0.0, 0.0, 0.0), lifted=0.0):
    """The prism's bottom `off_centre` metres along the cube's x from its top's centre and `lifted` above
    it, the pinch point at the prism's centre (plus `hand_offset`), the finger line along the cube's
    axes."""
    bottom = _CUBE_TOP + [off_centre, 0.0, lifted]
    prism = bottom + [0.0, 0.0, constants.PRISM_HALF_SIZE[2]]
    return helpers.synthetic_world(prism_pos=prism, prism_bottom_pos=bottom, pinch_pos=prism + hand_offset,
                                   cube_pos=_CUBE_TOP - [0.0, 0.0, constants.CUBE_HALF_SIZE],
                                   cube_top_pos=_CUBE_TOP, contacts=_contacts(contacts))


def test_restack_may_start_only_where_the_pinched_prism_rests_on_the_cube_unstacked():
    restack = recovery.RestackConcept()
    assert restack.can_start(_world())
    assert not restack.can_start(_world(off_centre=0.005))  # Stacked: Stack's goal, and Restack's.
    assert not restack.can_start(_world(contacts=_PINCHED))  # Not on the cube.
    assert not restack.can_start(_world(contacts=_RESTING[:-1]))  # Finger 3 off it: not pinched.
    assert not restack.can_start(_world(contacts=_RESTING + (world_module.CONTACT_PRISM_TABLE,)))
    assert not restack.can_start(_world(hand_offset=(0.0, 0.11, 0.0)))  # Out of the hand.
    assert restack.succeeded(_world(off_centre=0.005), {})
    assert restack.failure(_world(hand_offset=(0.0, 0.11, 0.0)), {}).value == 'hand_too_far'


def test_stack_ends_stalled_after_resting_on_the_cube_unstacked_for_restack_s_stall_steps():
    stack_ending = recovery.StackEndingForRestack()
    assert recovery.RestackConfig().stall_steps == 6
    context = stack_ending.begin(_world(lifted=0.03))
    assert [stack_ending.failure(_world(), context) for _ in range(5)] == [None] * 5
    assert stack_ending.failure(_world(), context).value == 'stalled'
    assert [str(m) for m in stack_ending.measure(concept_module.Outcome.STALLED, _world(), context)] == [
        'steps resting on the cube unstacked 6 >= 6']


def test_the_stall_count_starts_again_off_the_cube_and_waits_for_restack_s_region():
    stack_ending = recovery.StackEndingForRestack(restack=recovery.RestackConcept(recovery.RestackConfig(
        stall_steps=3)))
    context = stack_ending.begin(_world(lifted=0.03))
    lifted_off = _world(lifted=0.01, contacts=_PINCHED)
    loose = _world(contacts=_RESTING[:-1])  # On the cube, but finger 3 off the prism.
    outcomes = [stack_ending.failure(world, context)
                for world in (_world(), _world(), lifted_off, _world(), _world(), loose, loose, _world())]
    assert [o and o.value for o in outcomes] == [None] * 7 + ['stalled']
    assert context['resting_steps'] == 5
    # Stack's own failures come first, and a check with no activation's context counts nothing.
    on_the_table = _world(contacts=_RESTING + (world_module.CONTACT_PRISM_TABLE,))
    assert stack_ending.failure(on_the_table, context).value == 'prism_touched_table'
    assert stack_ending.failure(_world(), {}) is None


def test_restack_s_config_is_checked():
    with pytest.raises(ValueError, match='stall_steps'):
        recovery.RestackConfig(stall_steps=0)
    with pytest.raises(ValueError, match='rise'):
        recovery.RestackConfig(rise=-0.02)


@pytest.mark.parametrize('network_name', library.NETWORKS)
def test_recovery_ends_the_learned_stack_where_it_stalls_its_policy_and_regions_as_they_were(network_name):
    plain = library.build(network_name, 'learned')['stack']
    node = library.build(network_name, 'learned', recovery=True)['stack']
    assert type(plain.definition) is stack.StackConcept
    assert isinstance(node.definition, recovery.StackEndingForRestack)
    assert node.definition.config == plain.definition.config
    assert node.validity.start_changes == plain.validity.start_changes == {'d_max': library.STACK_START_DISTANCE}
    assert type(node.policy) is type(plain.policy)
    # The region's terminals are the stalling Stack's: they end its activations.
    context = node.begin(_world(lifted=0.03))
    assert [node.validity.exit_reason(_world(), context) for _ in range(6)][-1].value == 'stalled'
    # The scripted Stack sets the prism down slowly and keeps its own ending.
    assert type(library.build(network_name, 'scripted', recovery=True)['stack'].definition) is stack.StackConcept


def test_the_rule_chooses_release_then_restack_wherever_they_may_start():
    network = library.multilevel('scripted', recovery=True)
    root = network[library.ROOT]
    assert root.children == library.MULTILEVEL_CHILDREN + ('release', 'restack')
    stack_index = root.children.index('stack')
    legal = np.zeros(root.num_children)
    legal[[stack_index, root.children.index('restack')]] = 1.0
    assert root.policy.select(None, legal, world=_world())[0] == root.children.index('restack')
    legal[root.children.index('release')] = 1.0
    assert root.policy.select(None, legal, world=_world())[0] == root.children.index('release')
    legal[-2:] = 0.0
    assert root.policy.select(None, legal, world=_world())[0] == stack_index


def test_a_failed_restack_is_blamed_on_the_stalled_stack_and_a_way_back_alone_on_the_first_to_fail():
    stalled = hierarchy.Termination(100, 'stack', concept_module.Outcome.STALLED, 9)
    lost = hierarchy.Termination(125, 'restack', concept_module.Outcome.HAND_TOO_FAR, 25)
    fell = hierarchy.Termination(127, 'release', concept_module.Outcome.PRISM_TIPPED, 2)
    root = hierarchy.Termination(127, library.ROOT, concept_module.Outcome.NO_VALID_CHILD, 127)
    selectors = {library.ROOT, library.GRASP}
    assert evaluation.failure_cause([stalled, lost, fell, root], selectors) == 'stack: stalled'
    assert evaluation.failure_cause([lost, fell, root], selectors) == 'restack: hand_too_far'


def _run(env, world, node, limit=None):
    """Runs control concept `node` from `world` until it ends; its outcome and the world then."""
    context = node.begin(world)
    for steps in range(1, (limit or node.step_limit) + 1):
        world = world_module.world_state_from_observation(env.step(node.act(world, context)).observation)
        outcome = node.definition.outcome(world, context, steps)
        if outcome is not None:
            return outcome, world
    return None, world


@pytest.mark.parametrize('seed', [0, 1])
def test_a_prism_set_down_off_the_cube_s_centre_is_stacked_again(seed):
    network = library.multilevel('scripted', recovery=True, grip='firm')
    env = tasks.load('grasp_and_stack', seed=seed)
    try:
        world = world_module.world_state_from_observation(env.reset().observation)
        for name in ('staging_1', 'orient', 'lift', 'staging_2'):
            outcome, world = _run(env, world, network[name])
            assert outcome.value == 'success', name
        # The scripted Stack plans for the cube where it is; moved 1.5 cm, the prism comes down off it. A
        # learned Stack in the network ends as `stalling` does.
        node = network['stack']
        stalling = recovery.StackEndingForRestack(node.definition.config, network['restack'].definition)
        node.begin(world)
        context = stalling.begin(world)
        helpers.move_cube(env, world.cube_pos + [0.015, 0.0, 0.0], world.cube_quat)
        for steps in range(1, node.step_limit + 1):
            world = world_module.world_state_from_observation(env.step(node.act(world, context)).observation)
            outcome = stalling.outcome(world, context, steps)
            if outcome is not None:
                break
        assert outcome.value == 'stalled'
        assert context['resting_steps'] == 6
        assert not stack.StackConcept().succeeded(world, {})
        loop = hierarchy.HierarchicalLoop(network, env, keep_trace=False)
        loop.world = world
        root = types.SimpleNamespace(node=network[library.ROOT])
        legal = loop.legal_actions(root)
        assert legal[root.node.children.index('restack')] == 1.0
        assert root.node.policy.select(None, legal, world=world)[0] == root.node.children.index('restack')
        outcome, world = _run(env, world, network['restack'])
        assert outcome.value == 'success'
        assert stack.StackConcept().succeeded(world, {})
    finally:
        env.close()
