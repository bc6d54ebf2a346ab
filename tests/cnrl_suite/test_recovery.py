"""Release, the network's way back from a prism tipped in the hand or a missed grasp: its region, its
goal, the rule that chooses it, Grasp ending where it may start, and the prism grasped anew in the full
task."""

import math
import types

import numpy as np
import pytest

from cnrl_suite import evaluation
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import recovery
from cnrl_suite import scripted
from cnrl_suite import staging
import tasks
from tasks import grasp as grasp_module
from tasks import lift
from tasks import orient
from tasks.shared import concept as concept_module
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import world as world_module
from tests.tasks import helpers

_ON_TABLE = np.array([0.0, 0.0, constants.PRISM_HALF_SIZE[2]])


def _tilted_xmat(degrees):
    """The prism's frame turned `degrees` about world x."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[1., 0., 0.], [0., c, -s], [0., s, c]]).reshape(-1)


def _contacts(*which):
    flags = np.zeros(6)
    flags[list(which)] = 1.0
    return flags


_IN_THE_HAND = _contacts(world_module.CONTACT_PRISM_TABLE, world_module.CONTACT_PRISM_HAND)


def _world(tilt=25.0, hand_offset=(0.0, 0.0, 0.02), prism_pos=_ON_TABLE, contacts=_IN_THE_HAND, gap=0.04):
    """The prism `tilt` degrees over, the opposed fingertips `gap` apart about the pinch point (4 cm: on
    the prism)."""
    pinch = np.asarray(prism_pos) + hand_offset
    return helpers.synthetic_world(prism_pos=prism_pos, prism_xmat=_tilted_xmat(tilt), pinch_pos=pinch,
                                   thumb_tip_pos=pinch - [gap / 2, 0.0, 0.0],
                                   finger_3_tip_pos=pinch + [gap / 2, 0.0, 0.0], contacts=contacts)


def test_release_may_start_only_over_a_prism_tipped_past_grasp_s_limit_near_the_hand():
    release = recovery.ReleaseConcept()
    assert release.config.start_tilt == 15.0  # Grasp's tip limit.
    assert release.can_start(_world(tilt=25.0))
    assert not release.can_start(_world(tilt=10.0))  # Upright enough for Grasp itself.
    assert not release.can_start(_world(tilt=85.0))  # On its side: past `fallen_tilt`.
    assert not release.can_start(_world(hand_offset=(0.2, 0.0, 0.0)))  # Far from the hand.
    assert release.can_start(_world(contacts=_contacts(world_module.CONTACT_PRISM_TABLE)))  # Let go as it tipped.
    lifted = _ON_TABLE + np.array([0.0, 0.0, 0.1])
    assert not release.can_start(_world(prism_pos=lifted))  # Lifted: Staging-2's and Stack's to handle.


def _closed_hand(gap, contacts=_contacts(world_module.CONTACT_PRISM_TABLE), tilt=0.0):
    """A standing prism with the hand 1 cm above its centre and the opposed fingertips `gap` apart."""
    return _world(tilt=tilt, hand_offset=(0.0, 0.0, 0.01), contacts=contacts, gap=gap)


def test_release_may_start_where_the_hand_closed_beside_a_standing_prism():
    release = recovery.ReleaseConcept()
    assert release.config.missed_grasp_pinch == 0.032  # Lift's missed grasp.
    assert release.can_start(_closed_hand(0.030))
    assert not release.can_start(_closed_hand(0.035))  # Not closed so far.
    pinching = _contacts(world_module.CONTACT_PRISM_TABLE, world_module.CONTACT_PRISM_THUMB,
                         world_module.CONTACT_PRISM_FINGER_3)
    assert not release.can_start(_closed_hand(0.030, contacts=pinching))  # On the prism: a grasp.
    only_tipped = recovery.ReleaseConcept(recovery.ReleaseConfig(missed_grasp_pinch=None))
    assert not only_tipped.can_start(_closed_hand(0.030))
    assert only_tipped.can_start(_closed_hand(0.030, tilt=25.0))


def test_grasp_ends_where_release_may_start_after_a_missed_grasp():
    release = recovery.ReleaseConcept()
    grasp = recovery.GraspEndingForRelease(release)
    assert grasp.failure(_closed_hand(0.030), {}).value == 'grasp_missed'
    assert [str(m) for m in grasp.measure(grasp.failure(_closed_hand(0.030), {}), _closed_hand(0.030), {})] == [
        'fingertip gap 0.03 m < 0.032 m']
    assert grasp.failure(_closed_hand(0.035), {}) is None
    assert grasp.failure(_closed_hand(0.030, tilt=25.0), {}).value == 'prism_tipped'  # Grasp's own first.
    plain = recovery.GraspEndingForRelease(recovery.ReleaseConcept(recovery.ReleaseConfig(missed_grasp_pinch=None)))
    assert plain.failure(_closed_hand(0.030), {}) is None
    assert isinstance(library.multilevel('scripted', recovery=True)[library.GRASP].definition,
                      recovery.GraspEndingForRelease)
    assert type(library.multilevel('scripted')[library.GRASP].definition) is grasp_module.GraspConcept


def test_release_succeeds_once_the_prism_stands_clear_of_the_risen_hand():
    release = recovery.ReleaseConcept()
    context = release.begin(_world(tilt=25.0))  # The hand began 2 cm above the prism's centre.
    risen = (0.0, 0.0, 0.02 + release.config.rise)
    standing = _contacts(world_module.CONTACT_PRISM_TABLE)
    assert release.succeeded(_world(tilt=2.0, hand_offset=risen, contacts=standing), context)
    assert not release.succeeded(_world(tilt=8.0, hand_offset=risen, contacts=standing), context)  # Leaning.
    assert not release.succeeded(_world(tilt=2.0, hand_offset=(0.0, 0.0, 0.04), contacts=standing),
                                 context)  # Not risen.
    assert not release.succeeded(_world(tilt=2.0, hand_offset=risen), context)  # Still touching the hand.
    assert release.failure(_world(tilt=85.0), context).value == 'prism_tipped'
    assert release.failure(_world(hand_offset=(0.0, 0.2, 0.0)), context).value == 'hand_too_far'


def test_release_tilts_must_be_ordered():
    with pytest.raises(ValueError, match='upright_tilt < start_tilt < fallen_tilt'):
        recovery.ReleaseConfig(upright_tilt=20.0)


def test_a_failed_release_leaves_the_blame_with_the_concept_that_lost_the_prism():
    dropped = hierarchy.Termination(90, 'staging_2', concept_module.Outcome.PRISM_TOUCHED_TABLE, 36)
    fell = hierarchy.Termination(92, 'release', concept_module.Outcome.PRISM_TIPPED, 2)
    stalled = hierarchy.Termination(150, 'orient', concept_module.Outcome.TIME_LIMIT, 50)
    root = hierarchy.Termination(150, library.ROOT, concept_module.Outcome.NO_VALID_CHILD, 92)
    selectors = {library.ROOT, library.GRASP}
    assert evaluation.failure_cause([dropped, fell, root], selectors) == 'staging_2: prism_touched_table'
    assert evaluation.failure_cause([fell, root], selectors) == 'release: prism_tipped'  # Alone, it is blamed.
    assert evaluation.failure_cause([dropped, fell, stalled, root], selectors) == 'orient: time_limit'


@pytest.mark.parametrize('network_name', library.NETWORKS)
def test_recovery_adds_release_and_restack_last_and_the_rule_chooses_release_wherever_it_may_start(network_name):
    network = library.build(network_name, 'scripted', recovery=True)
    root = network[library.ROOT]
    assert root.children == library.root_children(network_name) + ('release', 'restack')
    assert library.root_children(network_name) == root.children[:-2]
    release = root.children.index('release')
    only_release = np.zeros(root.num_children)
    only_release[release] = 1.0
    assert root.policy.select(None, only_release, world=_world(tilt=25.0))[0] == release
    without = library.build(network_name, 'scripted')[library.ROOT]
    legal = np.array([1.0] + [0.0] * (root.num_children - 1))
    upright = _world(tilt=0.0, hand_offset=(0.0, 0.0, 0.2))
    assert root.policy.select(None, legal, world=upright)[0] == without.policy.select(None, legal[:-2],
                                                                                      world=upright)[0] == 0


def _orient_over_the_prism(env):
    """The world after the scripted Staging-1 and Orient."""
    timestep = env.reset()
    world = world_module.world_state_from_observation(timestep.observation)
    for definition, controller in ((staging.Staging1Concept(), scripted.Staging1Controller()),
                                   (orient.OrientConcept(), scripted.ScriptedOrient())):
        controller.reset(world)
        context = definition.begin(world)
        for _ in range(definition.step_limit):
            timestep = env.step(definition.joint_velocities(controller(world)))
            world = world_module.world_state_from_observation(timestep.observation)
            if definition.succeeded(world, context):
                break
        assert definition.succeeded(world, context), definition.name
    return world


_CLOSE = np.concatenate([np.zeros(constants.NUM_ARM_JOINTS), [5.0, 0.0, 5.0]])  # The opposed fingers.


def _tip_the_prism_in_the_hand(env):
    """After Orient, the fingers closed on the prism, then the wrist turned until the prism leans past
    20 degrees on its bottom edge: a Lift gone wrong."""
    _orient_over_the_prism(env)
    for _ in range(30):
        timestep = env.step(_CLOSE)
        world = world_module.world_state_from_observation(timestep.observation)
        if world.contacts[world_module.CONTACT_PRISM_THUMB] and world.contacts[world_module.CONTACT_PRISM_FINGER_3]:
            break
    turn = _CLOSE.copy()
    turn[4] = -0.8  # Joint 5, the wrist, rad/s.
    for _ in range(30):
        timestep = env.step(turn)
        world = world_module.world_state_from_observation(timestep.observation)
        if geometry.tilt_degrees(world.prism_xmat) > 20.0:
            return world
    raise AssertionError('the prism did not tip in the hand')


def _close_the_hand_beside_the_prism(env):
    """After Orient, the prism moved 7 cm aside of the finger line, standing, and the fingers closed on
    nothing: a missed grasp."""
    world = _orient_over_the_prism(env)
    line = (world.thumb_tip_pos - world.finger_3_tip_pos)[:2]
    aside = np.array([-line[1], line[0], 0.0]) / np.linalg.norm(line)
    helpers.move_prism(env, world.prism_pos + 0.07 * aside)
    for _ in range(30):
        world = world_module.world_state_from_observation(env.step(_CLOSE).observation)
        if lift.LiftConcept().pinch(world) < 0.031:
            return world
    raise AssertionError('the fingers did not close')


@pytest.mark.parametrize('seed', [0, 1])
@pytest.mark.parametrize('lose_the_grasp, grasp_ends, legal_then', [
    (_tip_the_prism_in_the_hand, 'prism_tipped', [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),  # Without Release: none.
    (_close_the_hand_beside_the_prism, 'grasp_missed', [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),  # Staging-1, not Grasp.
])
def test_a_grasp_gone_wrong_is_released_and_the_prism_may_be_grasped_anew(seed, lose_the_grasp, grasp_ends,
                                                                          legal_then):
    network = library.multilevel('scripted', recovery=True)
    env = tasks.load('grasp_and_stack', seed=seed)
    try:
        world = lose_the_grasp(env)
        assert network[library.GRASP].definition.failure(world, {}).value == grasp_ends
        loop = hierarchy.HierarchicalLoop(network, env, keep_trace=False)
        root = types.SimpleNamespace(node=network[library.ROOT])
        loop.world = world
        legal = loop.legal_actions(root)
        assert legal.tolist() == legal_then
        release_index = root.node.children.index('release')
        assert root.node.policy.select(None, legal, world=world)[0] == release_index  # The rule: Release.
        release = network['release']
        context = release.begin(world)
        for steps in range(1, release.step_limit + 1):
            timestep = env.step(release.act(world, context))
            world = world_module.world_state_from_observation(timestep.observation)
            outcome = release.definition.outcome(world, context, steps)
            if outcome is not None:
                break
        assert outcome.value == 'success', outcome
        assert geometry.tilt_degrees(world.prism_xmat) < release.definition.config.upright_tilt
        loop.world = world
        legal = loop.legal_actions(root)
        assert legal[library.root_children('multilevel').index('grasp')] == 1.0  # Grasp may start again.
        assert legal[release_index] == 0.0
    finally:
        env.close()
