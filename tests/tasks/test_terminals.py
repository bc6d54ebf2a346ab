"""Each Appendix B terminal condition, set up by a constructed state, ends the episode as it should."""

import re
import numpy as np
import pytest

import tasks
from tasks import lift
from tasks import stack
from tasks.shared import concept
from tasks.shared import constants
from tasks.shared import geometry
from tests.tasks import helpers

Outcome = concept.Outcome


def _step_once(env):
    timestep = env.step(helpers.zero_action(env))
    return timestep, env.task.outcome


def _assert_terminal(timestep, outcome, expected):
    assert outcome is expected
    assert timestep.last()
    assert timestep.discount == 0.0


def test_orient_hand_too_far():
    env = tasks.load('orient', seed=0)
    env.reset()
    helpers.move_prism(env, [0.35, -0.2, constants.PRISM_HALF_SIZE[2]])
    _assert_terminal(*_step_once(env), Outcome.HAND_TOO_FAR)


def test_orient_prism_tipped():
    env = tasks.load('orient', seed=0)
    env.reset()
    prism = env.task.world_state.prism_pos.copy()
    tilt = np.radians(30)
    prism[2] = 0.06  # In the air, so it is still tipped after one 50 ms step of falling.
    helpers.move_prism(env, prism, [np.cos(tilt / 2), np.sin(tilt / 2), 0., 0.])
    _assert_terminal(*_step_once(env), Outcome.PRISM_TIPPED)


@pytest.mark.parametrize('margin, expected', [(None, None), (10.0, Outcome.TURNED_AWAY)])
def test_orient_turn_away_margin_ends_an_episode_only_when_set(margin, expected):
    env = tasks.load('orient', seed=0, turn_away_margin=margin)
    env.reset()
    start = env.task.context['theta_xy_start']
    # Turn the prism under the hand so that the finger line is 20 degrees further from its grasp axis.
    line = geometry.finger_line(env.task.world_state.pinch_xmat)
    yaw = np.arctan2(-line[0], line[1]) + np.radians(start + 20.0)  # The prism's y axis at yaw 0 is +y.
    helpers.move_prism(env, env.task.world_state.prism_pos, [np.cos(yaw / 2), 0., 0., np.sin(yaw / 2)])
    timestep, outcome = _step_once(env)
    assert env.task.definition.errors(env.task.world_state)[1] == pytest.approx(start + 20.0, abs=3.0)
    if expected is None:
        assert not timestep.last() and outcome is None
    else:
        _assert_terminal(timestep, outcome, expected)


@pytest.mark.parametrize('height, turn, expected', [(None, 45.0, None), (0.03, 45.0, Outcome.DESCENDED_MISALIGNED),
                                                    (0.03, 0.0, None)])
def test_orient_misaligned_height_ends_an_unturned_descent_only_when_set(height, turn, expected):
    env = tasks.load('orient', seed=0, misaligned_height=height, turn_away_margin=None)
    env.reset()
    world = env.task.world_state
    line = geometry.finger_line(world.pinch_xmat)
    yaw = np.arctan2(-line[0], line[1]) + np.radians(turn)  # The prism's y axis at yaw 0 is +y.
    # The prism held in the air beside the pinch point, so that the goal is 1 cm under it; a 50 ms fall
    # takes the goal 1.2 cm further down, still within the 3 cm.
    goal_to_centre = env.task.definition.config.pre_grasp_height
    prism = world.pinch_pos + np.array([0.03, 0., -0.01 - goal_to_centre])
    helpers.move_prism(env, prism, [np.cos(yaw / 2), 0., 0., np.sin(yaw / 2)])
    timestep, outcome = _step_once(env)
    if expected is None:
        assert not timestep.last() and outcome is None
    else:
        _assert_terminal(timestep, outcome, expected)


def test_orient_success_in_lift_start_state_pays_the_bonus():
    env = tasks.load('orient', seed=0)
    env.reset()
    # Lift starts in Orient's success set: put the orient world in a Lift start state.
    config = lift.LiftConfig(start_joint_speed=0.0)  # A still hand: Orient must succeed at its first step.
    lift.start_state(config)(env.physics, env.task.world, env.task.poser, np.random.RandomState(2))
    env.physics.forward()
    timestep, outcome = _step_once(env)
    _assert_terminal(timestep, outcome, Outcome.SUCCESS)
    assert timestep.reward == pytest.approx(env.task.definition.config.bonus)  # gamma_0 = 1.


def test_orient_time_limit_is_a_truncation():
    env = tasks.load('orient', seed=0)
    env.reset()
    steps = 0
    timestep = None
    while timestep is None or not timestep.last():
        timestep = env.step(helpers.zero_action(env))
        steps += 1
    assert env.task.outcome is Outcome.TIME_LIMIT
    assert steps == constants.SUBTASK_STEP_LIMIT
    assert timestep.discount == 1.0


def test_lift_success():
    env = tasks.load('lift', seed=0)
    env.reset()
    prism = env.task.world_state.prism_pos.copy()
    prism[2] = 0.1  # 8.5 cm above rest; one step of falling loses about 1.2 cm.
    helpers.move_prism(env, prism)
    timestep, outcome = _step_once(env)
    _assert_terminal(timestep, outcome, Outcome.SUCCESS)
    assert timestep.reward == pytest.approx(env.task.definition.config.bonus)


def test_lift_success_can_need_a_grasp_deep_in_the_hand():
    definition = lift.LiftConcept(lift.LiftConfig(grasp_depth_max=0.01))
    down = np.array([[1., 0., 0.], [0., -1., 0.], [0., 0., -1.]])  # Pinch z points down.
    lifted = dict(pinch_pos=[0., 0., 0.2], pinch_xmat=down.reshape(-1))
    deep = helpers.synthetic_world(prism_pos=[0., 0., 0.195], **lifted)  # 5 mm out of the hand.
    shallow = helpers.synthetic_world(prism_pos=[0., 0., 0.185], **lifted)  # 15 mm out.
    assert definition.grasp_depth(deep) == pytest.approx(0.005)
    assert definition.grasp_depth(shallow) == pytest.approx(0.015)
    assert definition.succeeded(deep, {}) and not definition.succeeded(shallow, {})
    assert lift.LiftConcept().succeeded(shallow, {})  # Off by default: the paper's height alone.
    # The bonus only at success; lifted in a shallow grasp, the pinch pays but the height does not.
    pinched = dict(contacts=[0., 0., 1., 0., 1., 1.], thumb_tip_pos=[0.02, 0., 0.2], finger_3_tip_pos=[-0.02, 0., 0.2])
    deep = deep._replace(**{k: np.asarray(v) for k, v in pinched.items()})
    shallow = shallow._replace(**{k: np.asarray(v) for k, v in pinched.items()})
    config = definition.config
    assert definition.reward(deep, {}, 0) == config.bonus
    assert definition.reward(shallow, {}, 0) == pytest.approx(config.w_p)
    assert lift.LiftConcept().reward(shallow, {}, 0) == lift.LiftConfig().bonus


def test_lift_prism_left_cylinder():
    env = tasks.load('lift', seed=0)
    env.reset()
    prism = env.task.world_state.prism_pos.copy()
    prism[0] += 0.05  # The cylinder's radius is 4 cm.
    helpers.move_prism(env, prism)
    _assert_terminal(*_step_once(env), Outcome.PRISM_LEFT_CYLINDER)


@pytest.mark.parametrize('below, expected', [(None, None), (0.01, Outcome.HAND_TOO_LOW)])
def test_lift_hand_below_the_prism_is_an_optional_terminal(below, expected):
    env = tasks.load('lift', seed=0, hand_below_prism=below)
    env.reset()
    prism = env.task.world_state.prism_pos.copy()
    prism[2] = env.task.world_state.pinch_pos[2] + 0.03  # Lifted over the open hand, short of eps_h.
    helpers.move_prism(env, prism)
    timestep, outcome = _step_once(env)
    assert env.task.world_state.prism_pos[2] - env.task.world_state.pinch_pos[2] > 0.01
    if expected is None:
        assert not timestep.last() and outcome is None
    else:
        _assert_terminal(timestep, outcome, expected)


@pytest.mark.parametrize('limit, expected', [(None, None), (15.0, Outcome.PRISM_TIPPED)])
def test_lift_tip_limit_is_an_optional_terminal(limit, expected):
    env = tasks.load('lift', seed=0, tip_limit=limit)
    env.reset()
    prism = env.task.world_state.prism_pos.copy()
    tilt = np.radians(30)
    prism[2] = 0.025  # Clear of the table when tipped; it settles to about 25 degrees in one step.
    helpers.move_prism(env, prism, [np.cos(tilt / 2), np.sin(tilt / 2), 0., 0.])
    timestep, outcome = _step_once(env)
    assert geometry.tilt_degrees(env.task.world_state.prism_xmat) > 20.0
    if expected is None:
        assert not timestep.last() and outcome is None
    else:
        _assert_terminal(timestep, outcome, expected)


def test_lift_tip_limit_must_be_positive_or_off():
    with pytest.raises(ValueError, match=re.escape('`tip_limit` must be in (0, 180] or None, got 0.0')):
        tasks.make_config('lift', tip_limit=0.0)


def test_lift_hand_too_far():
    env = tasks.load('lift', seed=0)
    env.reset()
    env.physics.data.qpos[env.task.world.indices['qpos'][:6]] = constants.HOME_ARM_QPOS
    env.physics.forward()
    _assert_terminal(*_step_once(env), Outcome.HAND_TOO_FAR)


def test_lift_grasp_missed_when_the_fingers_close_on_air():
    env = tasks.load('lift', seed=0)
    env.reset()
    prism = env.task.world_state.prism_pos.copy()
    helpers.move_prism(env, prism + [0., 0.015, 0.])  # Out from between the fingers, in the cylinder.
    finger_qpos = env.task.world.indices['qpos'][constants.NUM_ARM_JOINTS:]
    env.physics.data.qpos[finger_qpos] = constants.FINGER_RANGE[1]  # Fully closed: 3.0 cm apart.
    env.physics.forward()
    _assert_terminal(*_step_once(env), Outcome.GRASP_MISSED)


def test_lift_closed_fingers_on_the_prism_are_no_miss():
    env = tasks.load('lift', seed=0)
    env.reset()
    for _ in range(25):  # The arm still, the opposed fingers closing at full speed: a pinch.
        timestep = env.step(np.array([0., 0., 0., 5., 5.]))
    definition = env.task.definition
    world = env.task.world_state
    assert definition.pinched(world, definition.pinch(world))
    assert env.task.outcome is None and not timestep.last()


def test_stack_prism_touched_table():
    env = tasks.load('stack', seed=0)
    env.reset()
    cube = env.task.world_state.cube_pos
    helpers.move_prism(env, [cube[0] + 0.1, cube[1], constants.PRISM_HALF_SIZE[2] - 1e-4])
    _assert_terminal(*_step_once(env), Outcome.PRISM_TOUCHED_TABLE)


def test_stack_prism_too_far_from_cube():
    env = tasks.load('stack', seed=0)
    env.reset()
    helpers.move_cube(env, [0.35, -0.35, constants.CUBE_HALF_SIZE])
    _assert_terminal(*_step_once(env), Outcome.PRISM_TOO_FAR_FROM_CUBE)


def _stack_the_prism(env):
    """Puts the held prism on the cube, lined up with it, in light contact."""
    world = env.task.world_state
    yaw = 2 * np.arctan2(world.cube_quat[3], world.cube_quat[0])
    centre = world.cube_top_pos + np.array([0., 0., constants.PRISM_HALF_SIZE[2] - 5e-4])
    grasp = stack.ReferenceGrasps()
    random_state = np.random.RandomState(0)
    grasp.ensure(env.physics, env.task.world, env.task.poser, random_state, 0.05)
    helpers.move_cube(env, world.cube_pos)
    env.physics.data.qpos[env.task.world.indices['cube_qpos'] + 3:][:4] = world.cube_quat
    grasp.place(env.physics, env.task.world, env.task.poser, random_state, centre, yaw)
    env.physics.forward()


def _cube_frame(line, turn_degrees):
    """A cube rotation matrix (row-major) whose x axis is the horizontal `line` turned about z."""
    turn = np.radians(turn_degrees)
    x = np.array([line[0], line[1], 0.])
    x /= np.linalg.norm(x)
    x = np.array([np.cos(turn) * x[0] - np.sin(turn) * x[1], np.sin(turn) * x[0] + np.cos(turn) * x[1], 0.])
    z = np.array([0., 0., 1.])
    return np.stack([x, np.cross(z, x), z], axis=1).reshape(9)


@pytest.mark.parametrize('height, above, offset, turn, expected', [
    (None, 0.005, 0.02, 0., None),
    (0.01, 0.005, 0., 0., None),
    (0.01, 0.005, 0.02, 0., Outcome.DESCENDED_MISALIGNED),
    (0.01, 0.005, 0., 30., Outcome.DESCENDED_MISALIGNED),
    (0.01, 0.02, 0.02, 30., None),
])
def test_stack_misaligned_height_ends_a_descent_off_the_cube_only_when_set(height, above, offset, turn,
                                                                          expected):
    env = tasks.load('stack', seed=0, misaligned_height=height, misaligned_offset=0.015)
    env.reset()
    world = env.task.world_state
    line = geometry.finger_line(world.pinch_xmat)
    # The cube's top `above` under the prism's bottom and `offset` beside it, turned `turn` from the line.
    world = world._replace(cube_top_pos=world.prism_bottom_pos + np.array([offset, 0., -above]),
                           cube_xmat=_cube_frame(line, turn))
    assert env.task.definition.errors(world)[1] == pytest.approx(turn, abs=1.0)  # The line is not quite level.
    assert env.task.definition.failure(world, env.task.context) is expected


def test_stack_success():
    env = tasks.load('stack', seed=0)
    env.reset()
    _stack_the_prism(env)
    timestep, outcome = _step_once(env)
    _assert_terminal(timestep, outcome, Outcome.SUCCESS)
    assert timestep.reward == pytest.approx(env.task.definition.config.bonus)


def test_grasp_and_stack_success():
    env = tasks.load('grasp_and_stack', seed=0)
    env.reset()
    _stack_the_prism(env)
    timestep, outcome = _step_once(env)
    _assert_terminal(timestep, outcome, Outcome.SUCCESS)
    assert timestep.reward == env.task.definition.config.w_stack


def test_grasp_and_stack_prism_off_table():
    env = tasks.load('grasp_and_stack', seed=0)
    env.reset()
    helpers.move_prism(env, [0.5, -0.4, constants.PRISM_HALF_SIZE[2]])
    _assert_terminal(*_step_once(env), Outcome.PRISM_OFF_TABLE)


def test_grasp_and_stack_time_limit():
    env = tasks.load('grasp_and_stack', seed=0)
    timestep = env.reset()
    steps = 0
    while not timestep.last():
        timestep = env.step(helpers.zero_action(env))
        steps += 1
    assert steps == constants.FULL_TASK_STEP_LIMIT
    assert env.task.outcome is Outcome.TIME_LIMIT
    assert timestep.discount == 1.0
