"""The hierarchical loop: nesting, masking, validity exits, SMDP rewards, counts, the no-op variant."""

import re
import types

import numpy as np
import pytest

from cnrl_suite import concepts
from cnrl_suite import hierarchy
from cnrl_suite import library
import tasks
from tasks.shared import concept as concept_module
from tests.tasks import helpers

Outcome = concept_module.Outcome
GAMMA = hierarchy.DEFAULT_SELECTOR_GAMMA


def _loop(network_name='multilevel', seed=0, **kwargs):
    return hierarchy.HierarchicalLoop(library.build(network_name, 'scripted', **kwargs), seed=seed)


def test_nested_selectors_hand_control_down_and_back():
    loop = _loop()
    summary = loop.run_episode()
    assert summary.success
    paths = {record.path for record in loop.trace}
    assert ('grasp_and_stack', 'grasp', 'orient') in paths
    assert ('grasp_and_stack', 'grasp', 'lift') in paths
    assert ('grasp_and_stack', 'staging_2') in paths
    # Lift's success is Grasp's success: both end on the same step and the root picks next.
    ends = {(t.concept, t.reason) for r in loop.trace for t in r.terminations}
    assert ('lift', Outcome.SUCCESS) in ends and ('grasp', Outcome.SUCCESS) in ends
    lift_end = next(r.step for r in loop.trace for t in r.terminations if t.concept == 'lift')
    grasp_end = next(r.step for r in loop.trace for t in r.terminations if t.concept == 'grasp')
    assert lift_end == grasp_end
    assert [d.selector for d in loop.decision_log] == [
        'grasp_and_stack', 'grasp_and_stack', 'grasp', 'grasp', 'grasp_and_stack', 'grasp_and_stack']


def test_counts_transitions_and_decisions_separately():
    loop = _loop()
    first = loop.run_episode()
    assert first.env_steps == len(loop.trace) == loop.env_steps
    assert first.decisions == {'grasp_and_stack': 4, 'grasp': 2}
    second = loop.run_episode()
    assert loop.env_steps == first.env_steps + second.env_steps
    assert loop.decisions['grasp_and_stack'] == first.decisions['grasp_and_stack'] + second.decisions['grasp_and_stack']
    assert loop.episodes == 2


def test_times_the_environment_and_the_concepts_apart(monkeypatch):
    loop = _loop()
    ticks = iter(range(10 ** 6))  # A clock that moves one second a reading: each timed span is exact.
    monkeypatch.setattr(hierarchy, 'time', types.SimpleNamespace(perf_counter=lambda: float(next(ticks))))
    summary = loop.run_episode()
    # One reset and each step's environment call, one second each; each step's policy one second.
    assert loop.timing == {'environment_seconds': summary.env_steps + 1.0,
                           'concept_seconds': float(summary.env_steps)}


def test_masking_excludes_children_outside_their_region():
    loop = _loop()
    loop.reset()
    root = loop.pending_selector()
    legal = loop.legal_actions(root)
    # At the start the hand is far from the prism, out of Orient's and Lift's regions, so Grasp has no
    # child to run; the prism rests on the table, so Staging-2 (needs it lifted) and Stack (it touches
    # the table, a Stack failure) may not start either.
    assert legal.tolist() == [1., 0., 0., 0.]
    with pytest.raises(ValueError, match="chose 'grasp', which is masked out"):
        loop.decide(1)


def test_a_rule_choosing_a_masked_child_is_refused():
    always_stack = concepts.RuleSelector(lambda world, legal: 3, 4)
    loop = hierarchy.HierarchicalLoop(library.multilevel('scripted', root_policy=always_stack), seed=0)
    with pytest.raises(ValueError, match='masked out'):
        loop.run_episode()


def test_validity_exit_mid_run_returns_control_to_the_parent():
    loop = _loop()
    loop.reset()
    while loop.active_path[-1:] != ('lift',):
        assert loop.advance(max_steps=1) == 'paused'
    loop.advance(max_steps=3)
    prism = loop.world.prism_pos.copy()
    prism[0] += 0.05  # Out of Lift's 4 cm cylinder; Grasp's own region still holds.
    helpers.move_prism(loop.environment, prism)
    loop.advance(max_steps=1)
    ends = [(t.concept, t.reason) for t in loop.trace[-1].terminations]
    assert ends == [('lift', Outcome.PRISM_LEFT_CYLINDER)]
    assert re.fullmatch(r'prism_left_cylinder \(prism drift 0\.0[5-6]\d* m > 0\.04 m\)',
                        loop.trace[-1].terminations[0].description)
    assert loop.active_path == ('grasp_and_stack', 'grasp')
    assert loop.pending_selector().node.name == 'grasp'


def test_the_episode_time_limit_ends_the_concepts_it_cuts_short():
    # Staging-1 takes 23 steps at seed 0, so a 30-step episode ends 7 steps into Grasp's Orient.
    loop = hierarchy.HierarchicalLoop(library.build('multilevel', 'scripted'),
                                      tasks.load('grasp_and_stack', seed=0, step_limit=30))
    summary = loop.run_episode()
    assert summary.outcome is Outcome.TIME_LIMIT
    assert [(t.concept, t.reason, t.steps) for t in loop.trace[-1].terminations] == [
        ('orient', Outcome.TIME_LIMIT, 7), ('grasp', Outcome.TIME_LIMIT, 7),
        ('grasp_and_stack', Outcome.TIME_LIMIT, 30)]
    assert [t.concept for t in loop.last_terminations] == ['staging_1', 'orient', 'grasp', 'grasp_and_stack']
    assert [t.how for t in loop.trace[-1].terminations] == [
        "the episode's time_limit", "the episode's time_limit", 'time_limit']
    assert [t.description for t in loop.trace[-1].terminations] == [
        "the episode's time_limit (steps 30 >= 30)", "the episode's time_limit (steps 30 >= 30)",
        'time_limit (steps 30 >= 30)']


def test_a_selector_with_no_valid_child_ends_the_episode_and_says_why():
    loop, events = _loop(), []
    loop.logger = types.SimpleNamespace(write=events.append)
    loop.reset()
    half = np.radians(40.0) / 2  # Tipped 40 degrees about x: no child of the root may run.
    helpers.move_prism(loop.environment, loop.world.prism_pos + [0., 0., 0.01], (np.cos(half), np.sin(half), 0, 0))
    assert loop.advance() == 'episode_end'
    assert loop.outcome is Outcome.NO_VALID_CHILD and loop.episodes == 1
    assert [e['kind'] for e in events[-2:]] == ['terminations', 'episode']
    (end,) = events[-2]['terminations']
    assert (end.concept, end.reason) == ('grasp_and_stack', Outcome.NO_VALID_CHILD)
    tilt = r'prism_tipped: tilt \d+(\.\d+)? degrees > 15 degrees'
    assert re.fullmatch(rf'staging_1: {tilt}; grasp: {tilt}; staging_2: prism_touched_table: prism-table '
                        rf'contacts 1 > 0; stack: prism_too_far_from_cube: .*', end.detail), end.detail


def test_selector_environment_accumulates_discounted_reward_and_discounts_by_duration():
    loop = _loop(seed=2)
    environment = hierarchy.SelectorEnvironment(loop)
    timestep = environment.reset()
    assert timestep.first()
    assert timestep.observation['legal_actions'].tolist() == [1., 0., 0., 0.]
    assert timestep.observation['state'].shape == (11,)
    steps_before = len(loop.trace)
    timestep = environment.step(0)  # Staging-1 runs until it reaches the working area.
    rewards = [record.rewards['grasp_and_stack'] for record in loop.trace[steps_before:]]
    k = len(rewards)
    assert k > 1
    assert timestep.discount == pytest.approx(GAMMA ** k)
    assert timestep.reward == pytest.approx(sum(GAMMA ** i * r for i, r in enumerate(rewards)))
    assert rewards[-1] == library._FULL.config.w_stage1  # It ended in the working area.


def test_selector_environment_ends_on_success_with_zero_discount():
    loop = _loop(seed=2)
    environment = hierarchy.SelectorEnvironment(loop)
    timestep = environment.reset()
    rule = loop.network['grasp_and_stack'].policy
    while not timestep.last():
        choice, _ = rule.select(timestep.observation['state'], timestep.observation['legal_actions'],
                                world=loop.world)
        timestep = environment.step(choice)
    assert loop.outcome is Outcome.SUCCESS
    assert timestep.discount == 0.0
    assert environment.step(0).first()  # The next step starts a new episode.


def test_nested_selector_environment_episodes_are_activations():
    loop = _loop(seed=1)
    environment = hierarchy.SelectorEnvironment(loop, selector='grasp')
    timestep = environment.reset()
    assert loop.active_path == ('grasp_and_stack', 'grasp')
    # After Staging-1 the pinch point is 10 cm above the prism: in Orient's region, not yet Lift's.
    assert timestep.observation['legal_actions'].tolist() == [1., 0.]
    timestep = environment.step(0)  # Orient.
    assert timestep.mid()
    timestep = environment.step(1)  # Lift: its success ends Grasp's episode.
    assert timestep.last() and timestep.discount == 0.0
    assert timestep.reward > 0


def test_noop_variant_lets_invalid_children_be_chosen_for_one_step():
    loop = _loop(invalid_child='noop')
    loop.reset()
    root = loop.pending_selector()
    assert loop.legal_actions(root).tolist() == [1., 1., 1., 1.]
    loop.decide(3)  # Stack, outside its region at the start.
    loop.advance(max_steps=1)
    record = loop.trace[-1]
    np.testing.assert_array_equal(record.action, np.zeros(9))
    assert [(t.concept, t.reason) for t in record.terminations] == [
        ('stack', Outcome.CHOSEN_OUTSIDE_REGION)]
    assert loop.pending_selector() is root


def test_noop_variant_applies_to_a_nested_selector_too():
    loop = _loop(invalid_child='noop')
    loop.reset()
    loop.decide(1)  # Grasp, whose children cannot start while the hand is far from the prism.
    assert loop.pending_selector() is None  # It does not choose: it answers with a no-op step.
    loop.advance(max_steps=1)
    record = loop.trace[-1]
    assert record.path == ('grasp_and_stack', 'grasp')
    np.testing.assert_array_equal(record.action, np.zeros(9))
    assert [(t.concept, t.reason) for t in record.terminations] == [
        ('grasp', Outcome.CHOSEN_OUTSIDE_REGION)]


def test_scripted_two_level_network_solves_the_task():
    """The two-level network with a fixed rule must solve at least 90% of randomized episodes."""
    loop = _loop(seed=0)
    successes = sum(loop.run_episode().success for _ in range(30))
    assert successes >= 27


def test_deployment_validity_region_can_be_tighter_than_training():
    from cnrl_suite import validity  # pylint: disable=g-import-not-at-top
    from tasks import lift  # pylint: disable=g-import-not-at-top
    training = validity.ValidityRegion(lift.LiftConcept())
    deployment = validity.ValidityRegion(lift.LiftConcept(), cylinder_radius=0.005)
    world = helpers.synthetic_world(prism_pos=[0.11, 0., 0.015], pinch_pos=[0.1, 0., 0.03],
                                    thumb_tip_pos=[0.1, 0.06, 0.03], finger_3_tip_pos=[0.1, -0.06, 0.03])
    context = {'prism_start_xy': np.array([0.1, 0.])}
    assert training.contains(world, context)
    assert deployment.exit_reason(world, context) is Outcome.PRISM_LEFT_CYLINDER
    with pytest.raises(ValueError, match=r"unknown config fields \['radius'\]"):
        validity.ValidityRegion(lift.LiftConcept(), radius=0.1)


def test_a_start_region_narrows_where_a_concept_may_start_not_where_it_runs():
    from cnrl_suite import validity  # pylint: disable=g-import-not-at-top
    from tasks import stack  # pylint: disable=g-import-not-at-top
    training = validity.ValidityRegion(stack.StackConcept())
    deployment = validity.ValidityRegion(stack.StackConcept(), start_changes={'d_max': 0.08})
    # The prism's bottom 20 cm above the cube's top: inside Stack's 25 cm region, beyond 8 cm.
    world = helpers.synthetic_world(prism_bottom_pos=[0.1, 0., 0.27], cube_top_pos=[0.1, 0., 0.07])
    assert training.can_start(world) and not deployment.can_start(world)
    assert training.contains(world, {}) and deployment.contains(world, {})
    near = helpers.synthetic_world(prism_bottom_pos=[0.1, 0., 0.12], cube_top_pos=[0.1, 0., 0.07])
    assert deployment.can_start(near)
    with pytest.raises(ValueError, match=r"start region of 'stack': unknown config fields \['dmax'\]"):
        validity.ValidityRegion(stack.StackConcept(), start_changes={'dmax': 0.08})


def test_networks_deploy_stack_with_its_start_region():
    for name in library.NETWORKS:
        deployed = library.build(name, 'scripted')['stack'].validity
        assert deployed.start_changes == {'d_max': library.STACK_START_DISTANCE}
        assert library.build(name, 'scripted', regions='training')['stack'].validity.start_changes == {}
    with pytest.raises(ValueError, match="unknown validity regions 'trained'; valid choices are "
                                         "deployment, training"):
        library.build('multilevel', 'scripted', regions='trained')


def test_a_choice_outside_the_region_costs_the_invalid_choice_penalty():
    def noop_step(penalty):
        loop = hierarchy.HierarchicalLoop(library.build('multilevel', 'scripted', invalid_child='noop'),
                                          seed=0, invalid_choice_penalty=penalty)
        environment = hierarchy.SelectorEnvironment(loop)
        environment.reset()
        timestep = environment.step(3)  # Stack, outside its region at the start: one no-op step.
        assert loop.trace[-1].terminations[0].reason is Outcome.CHOSEN_OUTSIDE_REGION
        return timestep, loop.trace[-1].rewards['grasp_and_stack']

    (paper, step_reward), (penalized, _) = noop_step(0.0), noop_step(0.1)
    assert paper.reward == step_reward and paper.discount == pytest.approx(GAMMA)
    # 10% of the root's best step reward, w_stack, before the no-op step's own reward.
    assert penalized.reward == pytest.approx(step_reward - 0.1 * library._FULL.config.w_stack)
    assert penalized.discount == paper.discount
    with pytest.raises(ValueError, match='invalid_choice_penalty must be 0 or more, got -1'):
        hierarchy.HierarchicalLoop(library.build('multilevel', 'scripted'), seed=0, invalid_choice_penalty=-1)
