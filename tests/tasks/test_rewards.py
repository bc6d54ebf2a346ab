"""Appendix A's rewards: exact values at constructed states, and bounds along random rollouts."""

import numpy as np
import pytest

import tasks
from tasks import grasp_and_stack
from tasks import lift
from tasks import orient
from tasks.shared import shaping
from tests.tasks import helpers

_DOWN_ALONG_Y = np.array([[0., 1., 0.], [1., 0., 0.], [0., 0., -1.]]).reshape(-1)  # Pinch x = world y.
_DOWN_ALONG_X = np.array([[1., 0., 0.], [0., -1., 0.], [0., 0., -1.]]).reshape(-1)  # Pinch x = world x.


def test_orient_shaped_reward_by_hand():
    concept = orient.OrientConcept()
    prism = np.array([0.1, 0., 0.015])
    # Finger line along the prism's y (theta = 0), pinch d_max / 2 above the goal.
    half_d_max = concept.config.d_max / 2
    world = helpers.synthetic_world(prism_pos=prism, pinch_pos=prism + [0., 0., 0.015 + half_d_max],
                                    pinch_xmat=_DOWN_ALONG_Y)
    expected = 0.5 * 1.0 + 0.5 * (1.0 - 0.5 ** 0.4)  # w_theta r_theta + w_d r_d.
    assert concept.reward(world, {}, t=0) == pytest.approx(expected)
    assert concept.reward(world, {}, t=25) == pytest.approx(expected / 2)  # gamma_t = 1 - 25/50.


def test_orient_misaligned_line_lowers_only_the_angular_term():
    concept = orient.OrientConcept()
    prism = np.array([0.1, 0., 0.015])
    goal = prism + [0., 0., 0.015]
    # Line along the prism's x: 90 degrees from y, the only grasp axis: r_theta = 1 - 0.5 ** 0.4.
    world = helpers.synthetic_world(prism_pos=prism, pinch_pos=goal, pinch_xmat=_DOWN_ALONG_X)
    expected = 0.5 * (1.0 - 0.5 ** 0.4) + 0.5 * 1.0
    assert concept.reward(world, {}, t=0) == pytest.approx(expected)
    assert not concept.succeeded(world, {})


def test_orient_paper_symmetric_axes_accept_either_horizontal_axis():
    concept = orient.OrientConcept(orient.OrientConfig(grasp_axes=('x', 'y')))
    prism = np.array([0.1, 0., 0.015])
    world = helpers.synthetic_world(prism_pos=prism, pinch_pos=prism + [0., 0., 0.015],
                                    pinch_xmat=_DOWN_ALONG_X)
    assert concept.succeeded(world, {})
    assert concept.reward(world, {}, t=10) == pytest.approx(0.8 * 50.0)


def test_lift_reward_cases():
    concept = lift.LiftConcept(lift.LiftConfig(alpha_p=0.4, w_p=0.5, w_h=0.5, touch_weight=0.5))
    prism = np.array([0.1, 0., 0.015])
    open_hand = helpers.synthetic_world(prism_pos=prism, thumb_tip_pos=[0., 0.06, 0.],
                                        finger_3_tip_pos=[0., -0.06, 0.])
    assert concept.reward(open_hand, {}, t=0) == 0.0  # p >= p_max: r_p = 0.
    half_open = helpers.synthetic_world(prism_pos=prism, pinch_pos=prism, thumb_tip_pos=[0., 0.0525, 0.],
                                        finger_3_tip_pos=[0., 0., 0.])
    w = 0.044  # r_p measures closure towards the prism's width.
    r_p = 1 - ((0.0525 - w) / (0.105 - w)) ** 0.4
    assert concept.reward(half_open, {}, t=0) == pytest.approx(0.5 * 0.5 * r_p)  # Half is for touching.
    thumb_on = half_open._replace(contacts=np.array([0., 0., 1., 0., 1., 0.]))
    assert concept.reward(thumb_on, {}, t=0) == pytest.approx(0.5 * (0.5 * r_p + 0.5 * 0.5))
    touching = np.array([0., 0., 1., 0., 1., 1.])  # The prism touches the hand: thumb and finger 3.
    pinched_half_lifted = helpers.synthetic_world(
        prism_pos=prism + [0., 0., 0.025], thumb_tip_pos=[0., 0.022, 0.], finger_3_tip_pos=[0., -0.022, 0.],
        contacts=touching)
    assert concept.reward(pinched_half_lifted, {}, t=0) == pytest.approx(0.5 + 0.5 * 0.5 ** 4)
    on_top = pinched_half_lifted._replace(contacts=np.array([0., 0., 1., 0., 1., 0.]))  # Thumb only.
    assert concept.reward(on_top, {}, t=0) < 0.5
    # Fingers as close but not on the prism: not pinched, unless the paper's literal p < eps_p is
    # selected; closing further on nothing earns less, unless the paper's r_p is.
    closed_on_nothing = pinched_half_lifted._replace(contacts=np.zeros(6), pinch_pos=prism + [0., 0., 0.025])
    assert concept.reward(closed_on_nothing, {}, t=0) == pytest.approx(0.5 * 0.5 * (1 - (0. / (0.105 - w)) ** 0.4))
    shut = helpers.synthetic_world(prism_pos=prism, pinch_pos=prism, thumb_tip_pos=[0., 0.015, 0.],
                                   finger_3_tip_pos=[0., -0.015, 0.])
    assert concept.reward(shut, {}, t=0) == pytest.approx(0.5 * 0.5 * (1 - (0.014 / (0.105 - w)) ** 0.4))
    # Closing beside the prism (offset along the finger line, the pinch frame's x here) pays less.
    beside = half_open._replace(pinch_pos=prism + [0.01, 0., 0.])
    assert concept.reward(beside, {}, t=0) == pytest.approx(concept.reward(half_open, {}, t=0) * (1 - 0.01 / 0.03))
    literal = lift.LiftConcept(lift.LiftConfig(alpha_p=0.4, w_p=0.5, w_h=0.5, pinch_needs_prism_contact=False,
                                               pinch_grip_width=0.0, centring_range=0.0))
    defaults = lift.LiftConcept()  # Linear r_p, w_p 0.2, no touch share.
    assert defaults.reward(half_open, {}, t=0) == pytest.approx(0.2 * (1 - (0.0525 - w) / (0.105 - w)))
    assert literal.reward(closed_on_nothing, {}, t=0) == pytest.approx(0.5 + 0.5 * 0.5 ** 4)
    assert literal.reward(shut, {}, t=0) == 0.5  # Closed on air counts as pinched: the hack TRPO found.
    lifted = helpers.synthetic_world(prism_pos=prism + [0., 0., 0.06])
    assert concept.reward(lifted, {}, t=40) == pytest.approx(0.2 * 50.0)


def test_lift_long_axis_centring_scales_the_whole_reward():
    centred = lift.LiftConcept(lift.LiftConfig(long_axis_range=0.04))
    paper = lift.LiftConcept()
    prism = np.array([0.1, 0., 0.015])
    # The prism's long axis (its x) along world y; the finger line (pinch x) along world x.
    off_centre = dict(prism_xmat=_DOWN_ALONG_Y)
    half_open = helpers.synthetic_world(prism_pos=prism, pinch_pos=prism + [0., 0.01, 0.],
                                        thumb_tip_pos=[0., 0.0525, 0.], finger_3_tip_pos=[0., 0., 0.], **off_centre)
    raised = prism + [0., 0., 0.025]
    pinched = helpers.synthetic_world(prism_pos=raised, pinch_pos=raised + [0., -0.01, 0.],
                                      thumb_tip_pos=[0., 0.022, 0.], finger_3_tip_pos=[0., -0.022, 0.],
                                      contacts=np.array([0., 0., 1., 0., 1., 1.]), **off_centre)
    lifted = helpers.synthetic_world(prism_pos=prism + [0., 0., 0.06], pinch_pos=prism + [0., 0.01, 0.06],
                                     **off_centre)
    for world, offset in ((half_open, 0.01), (pinched, -0.01), (lifted, 0.01)):
        assert centred.long_axis_offset(world) == pytest.approx(offset)
        assert paper.reward(world, {}, t=10) > 0
        assert centred.reward(world, {}, t=10) == pytest.approx(0.75 * paper.reward(world, {}, t=10))
    assert centred.reward(lifted, {}, t=10) == pytest.approx(0.75 * 0.8 * 50.0)  # The bonus too.
    at_centre = lifted._replace(pinch_pos=lifted.prism_pos)
    assert centred.reward(at_centre, {}, t=10) == paper.reward(at_centre, {}, t=10)
    at_the_end = lifted._replace(pinch_pos=lifted.prism_pos + [0., 0.05, 0.])
    assert centred.reward(at_the_end, {}, t=10) == 0.0
    with pytest.raises(ValueError, match='long_axis_range'):
        lift.LiftConfig(long_axis_range=-0.01)


def test_lift_grasp_depth_range_scales_the_whole_reward():
    deep = lift.LiftConcept(lift.LiftConfig(grasp_depth_range=0.04))
    paper = lift.LiftConcept()
    prism = np.array([0.1, 0., 0.015])
    # Identity frames: the hand's axis (pinch z, out of the palm) points up, so a prism's centre 1 cm above
    # the pinch point sits 1 cm out of the hand (grasp depth 0.01) and 1 cm below it, palm-wards, -0.01.
    raised = prism + [0., 0., 0.025]
    pinched = helpers.synthetic_world(prism_pos=raised, pinch_pos=raised - [0., 0., 0.01],
                                      thumb_tip_pos=[0., 0.022, 0.], finger_3_tip_pos=[0., -0.022, 0.],
                                      contacts=np.array([0., 0., 1., 0., 1., 1.]))
    assert deep.grasp_depth(pinched) == pytest.approx(0.01)
    assert deep.reward(pinched, {}, t=0) == pytest.approx(0.75 * paper.reward(pinched, {}, t=0))
    in_the_palm = pinched._replace(pinch_pos=raised + [0., 0., 0.01])  # Depth -0.01: no cut.
    assert deep.reward(in_the_palm, {}, t=0) == paper.reward(in_the_palm, {}, t=0) > 0
    lifted = helpers.synthetic_world(prism_pos=prism + [0., 0., 0.06], pinch_pos=prism + [0., 0., 0.03])
    assert deep.reward(lifted, {}, t=0) == pytest.approx(0.25 * 50.0)  # 3 cm out: the bonus too.
    both = lift.LiftConcept(lift.LiftConfig(grasp_depth_range=0.04, long_axis_range=0.04))
    aside = pinched._replace(pinch_pos=pinched.pinch_pos + [0.01, 0., 0.])  # The long axis is world x here.
    assert both.reward(aside, {}, t=0) == pytest.approx(0.75 * 0.75 * paper.reward(aside, {}, t=0))
    with pytest.raises(ValueError, match='grasp_depth_range'):
        lift.LiftConfig(grasp_depth_range=-0.01)


def test_full_task_stages():
    concept = grasp_and_stack.GraspAndStackConcept()
    config = concept.config
    prism = np.array([0.1, 0., 0.015])
    cube = np.array([-0.1, 0., 0.025])
    on_table = dict(prism_pos=prism, prism_bottom_pos=prism - [0., 0., 0.015], cube_pos=cube,
                    cube_top_pos=cube + [0., 0., 0.025])
    nothing = helpers.synthetic_world(pinch_pos=[0., 0.2, 0.3], **on_table)
    staged = helpers.synthetic_world(pinch_pos=prism + [0., 0., 0.1], **on_table)
    lifted_prism = prism + [0., 0., 0.08]
    grasped = helpers.synthetic_world(pinch_pos=lifted_prism, prism_pos=lifted_prism,
                                      prism_bottom_pos=lifted_prism - [0., 0., 0.015], cube_pos=cube,
                                      cube_top_pos=cube + [0., 0., 0.025])
    above_cube = cube + [0., 0., 0.025 + 0.05 + 0.015]
    staged_2 = helpers.synthetic_world(pinch_pos=above_cube, prism_pos=above_cube,
                                       prism_bottom_pos=above_cube - [0., 0., 0.015], cube_pos=cube,
                                       cube_top_pos=cube + [0., 0., 0.025])
    rewards = [concept.reward(w, {}, t=0) for w in (nothing, staged, grasped, staged_2)]
    assert rewards == [0.0, config.w_stage1, config.w_grasp, config.w_stage2]


@pytest.mark.parametrize('config_change', [dict(bonus=25.0), dict(w_theta=1.0, bonus=38.0)])
def test_bonus_must_beat_staying_in_the_best_shaped_state(config_change):
    # Staying earns best * (T + 1) / 2: 25.5 with the default weights, 38.25 with w_theta = 1.
    with pytest.raises(ValueError, match='must exceed'):
        orient.OrientConfig(**config_change)


@pytest.mark.parametrize('name', tasks.TASKS)
def test_rewards_stay_within_bounds_along_random_rollouts(name):
    env = tasks.load(name, seed=11)
    low, high = env.task.definition.reward_bounds()
    spec = env.action_spec()
    random_state = np.random.RandomState(0)
    timestep = env.reset()
    for _ in range(300):
        timestep = env.step(random_state.uniform(spec.minimum, spec.maximum))
        if timestep.reward is not None:
            assert low <= timestep.reward <= high


def test_stacks_reward_bound_covers_a_prism_turned_on_end():
    # theta_xy is measured in 3D: with Stack's two axes it passes 45 degrees once the finger line tilts
    # out of the cube's xy plane, and r_theta goes negative (a random-action soak found 11 such steps).
    config = tasks.make_config('stack')
    definition = tasks.make_definition('stack')
    lowest = config.w_theta * (1.0 - 1.5 ** config.alpha_theta)
    assert definition.reward_bounds() == (lowest, config.bonus)
    assert shaping.align_and_reach(config, config.d_max, 90.0, 90.0, 45.0) == lowest
    assert tasks.make_definition('orient').reward_bounds() == (0.0, 50.0)  # One axis: never below 0.
