"""Loading, action checks, determinism, start-state distributions and their contacts, state options."""

from dm_control import composer
from dm_control import mjcf
import numpy as np
import pytest

import cnrl_suite
import tasks
from tasks import grasp_and_stack
from tasks import lift
from tasks import orient
from tasks import stack
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import world as world_module
from tests.tasks import helpers


def test_task_names():
    assert cnrl_suite.TASKS == ('orient', 'lift', 'stack', 'grasp_and_stack')


def test_unknown_task_lists_the_valid_ones():
    with pytest.raises(ValueError, match="unknown task 'grasp'.*orient, lift, stack, grasp_and_stack"):
        cnrl_suite.load('grasp')


def test_unknown_override_names_the_field():
    with pytest.raises(ValueError, match=r"unknown LiftConfig fields \['lift_hieght'\]"):
        cnrl_suite.load('lift', lift_hieght=0.1)


def test_overrides_reach_the_config():
    env = cnrl_suite.load('lift', seed=0, lift_height=0.08)
    assert env.task.definition.config.lift_height == 0.08


@pytest.mark.parametrize('action, message', [
    (np.zeros(5), r'shape \(5,\), expected \(6,\)'),
    (np.array([0., np.nan, 0., 0., 0., 0.]), 'NaN'),
    (np.array([0., 0., 0., 0., 0., 3.]), r'entries \[5\] are outside'),
])
def test_bad_actions_are_rejected_before_the_physics(action, message):
    env = tasks.load('orient', seed=0)
    env.reset()
    qpos = env.physics.data.qpos.copy()
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.physics.data.qpos, qpos)


@pytest.mark.parametrize('name', tasks.TASKS)
def test_same_seed_same_trajectory(name):
    def rollout():
        env = tasks.load(name, seed=7)
        spec = env.action_spec()
        random_state = np.random.RandomState(3)
        observations = [env.reset().observation]
        for _ in range(60):
            timestep = env.step(random_state.uniform(spec.minimum, spec.maximum))
            observations.append(timestep.observation)
        return observations
    for a, b in zip(rollout(), rollout()):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.parametrize('task', ['orient', 'lift', 'stack', 'grasp_and_stack'])
def test_one_call_stepping_and_resets_match_composer_exactly(task):
    """FastEnvironment changes where time goes, not what the task computes: its steps and its resets
    (without the forward pass at MuJoCo's reset state) give composer's observations bit for bit."""
    fast = tasks.load(task, seed=5)
    reference = composer.Environment(tasks.make_task(task), random_state=5,
                                     strip_singleton_obs_buffer_dim=True,
                                     recompile_mjcf_every_episode=False, max_reset_attempts=5)
    spec = fast.action_spec()
    random_state = np.random.RandomState(0)
    a, b = fast.reset(), reference.reset()
    resets = 0
    for _ in range(320):
        for key in a.observation:
            np.testing.assert_array_equal(a.observation[key], b.observation[key])
        assert (a.step_type, a.reward, a.discount) == (b.step_type, b.reward, b.discount)
        resets += a.first()
        action = random_state.uniform(spec.minimum, spec.maximum)
        a, b = fast.step(action), reference.step(action)
    assert resets >= 3  # The first reset compiles the model; the others take the lighter path.


def _yaw(quat):
    return 2 * np.arctan2(quat[3], quat[0])


def test_prop_placement_stays_within_the_stated_ranges():
    env = tasks.load('grasp_and_stack', seed=2)
    tolerance = 2e-3  # Settling at reset moves a resting prop by well under a millimetre.
    for _ in range(40):
        env.reset()
        world = env.task.world_state
        for pos, quat, nominal in ((world.prism_pos, world.prism_quat, constants.PRISM_NOMINAL_XY),
                                   (world.cube_pos, world.cube_quat, constants.CUBE_NOMINAL_XY)):
            assert np.all(np.abs(pos[:2] - nominal) <= constants.PLACEMENT_RANGE + tolerance)
            assert abs(_yaw(quat)) <= constants.YAW_RANGE + tolerance
        assert np.linalg.norm(world.prism_pos[:2] - world.cube_pos[:2]) >= constants.MIN_PROP_SEPARATION - tolerance
        assert world.prism_pos[2] == pytest.approx(constants.PRISM_HALF_SIZE[2], abs=tolerance)
        assert np.any(world.joint_vel[:6] != 0)  # The paper's random initial joint velocities.


def test_starts_chain_where_the_previous_concept_ends():
    full = grasp_and_stack.GraspAndStackConcept()
    orient_concept = orient.OrientConcept()
    for name, check in (('orient', lambda w: full.stage(w) == 1),   # Where Staging-1 ends.
                        ('lift', lambda w: orient_concept.succeeded(w, {})),
                        ('stack', lambda w: full.stage(w) == 3)):  # Where Staging-2 ends.
        env = tasks.load(name, seed=4)
        for _ in range(15):
            env.reset()
            assert check(env.task.world_state), name
            assert env.task.definition.can_start(env.task.world_state), name


_ALLOWED_START_CONTACTS = {
    'orient': {('prism', 'table'), ('cube', 'table')},
    'lift': {('prism', 'table'), ('cube', 'table')},
    'stack': {('cube', 'table'), ('hand', 'prism')},
    'grasp_and_stack': {('prism', 'table'), ('cube', 'table')},
}


@pytest.mark.parametrize('name', tasks.TASKS)
def test_start_states_have_only_intended_contacts(name):
    env = tasks.load(name, seed=9)
    world = env.task.world
    kinds = {}
    for geom in world.hand.mjcf_model.find_all('geom'):
        kinds[env.physics.bind(geom).element_id] = 'hand'
    kinds[env.physics.bind(world.prism.geom).element_id] = 'prism'
    kinds[env.physics.bind(world.cube.geom).element_id] = 'cube'
    kinds[env.physics.bind(world.arena.table).element_id] = 'table'
    for _ in range(10):
        env.reset()
        data = env.physics.data
        for i in range(data.ncon):
            contact = data.contact[i]
            pair = tuple(sorted((kinds.get(contact.geom1, 'arm'), kinds.get(contact.geom2, 'arm'))))
            assert pair in _ALLOWED_START_CONTACTS[name], (name, pair)
            assert contact.dist > -2e-3, (name, pair, contact.dist)  # No interpenetration.
    if name == 'stack':
        assert env.task.world_state.contacts[world_module.CONTACT_PRISM_HAND] == 1.0


def test_stack_start_holds_the_prism():
    env = tasks.load('stack', seed=1)
    env.reset()
    start = env.task.world_state
    for _ in range(10):
        env.step(np.zeros(6))
    held = env.task.world_state
    offset = lambda w: w.prism_pos - w.pinch_pos
    assert geometry.distance(offset(start), offset(held)) < 5e-3


@pytest.mark.parametrize('tilt_deg, yaw_range', [(0.0, 0.5), (5.0, np.pi / 4)])
def test_stack_starts_tilted_and_turned_within_their_ranges(tilt_deg, yaw_range):
    env = tasks.load('stack', seed=3, start_tilt=np.radians(tilt_deg), start_yaw_range=yaw_range)
    tilts = []
    for _ in range(15):
        env.reset()
        world = env.task.world_state
        pointing = world.pinch_xmat.reshape(3, 3)[:, 2]  # The pinch frame's z: out of the palm.
        tilts.append(np.degrees(np.arccos(-pointing[2])))
        _, theta_xy, _ = env.task.definition.errors(world)
        assert theta_xy <= np.degrees(yaw_range) + 0.5
    assert max(tilts) <= tilt_deg + 0.5
    assert max(tilts) > tilt_deg / 4  # Tilted where asked, not pointing straight down.


def test_world_state_round_trips_through_the_full_observation():
    env = tasks.load('grasp_and_stack', seed=0)
    timestep = env.reset()
    rebuilt = world_module.world_state_from_observation(timestep.observation)
    for name in world_module.WorldState._fields:
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(env.task.world_state, name))
    with pytest.raises(KeyError, match="lacks 'world_state'"):
        world_module.world_state_from_observation(tasks.load('orient', seed=0).reset().observation)


def test_lift_signed_finger_line_is_a_state_option():
    pinch_xmat = np.array([[np.cos(0.3), -np.sin(0.3), 0.], [np.sin(0.3), np.cos(0.3), 0.],
                           [0., 0., 1.]]).reshape(-1)  # Finger line (pinch x) at 0.3 rad from world x.
    world = helpers.synthetic_world(pinch_xmat=pinch_xmat)
    context = {'prism_start_xy': np.zeros(2)}
    assert 'finger_line_yaw_pitch' not in lift.LiftConcept().features(world, context)
    concept = lift.LiftConcept(lift.LiftConfig(signed_finger_line=True))
    features = concept.features(world, context)
    assert list(features) == list(concept.feature_sizes())
    assert {name: value.size for name, value in features.items()} == concept.feature_sizes()
    # The prism's grasp axis is its y, the world's y here: the line is 90 - 17.2 degrees from it.
    np.testing.assert_allclose(features['finger_line_yaw_pitch'] * 90, (90 - np.degrees(0.3), 0),
                               atol=1e-9)
    env = tasks.load('lift', seed=0, signed_finger_line=True)
    assert env.observation_spec()['finger_line_yaw_pitch'].shape == (2,)


def _yawed(angle):
    """The row-major rotation matrix of a turn by `angle` radians about the world's z axis."""
    return np.array([[np.cos(angle), -np.sin(angle), 0.], [np.sin(angle), np.cos(angle), 0.],
                     [0., 0., 1.]]).reshape(-1)


def test_stack_signed_finger_line_is_a_state_option_measured_against_the_cube():
    world = helpers.synthetic_world(pinch_xmat=_yawed(0.3))  # Finger line 17.2 degrees from world x.
    assert 'finger_line_yaw_pitch' not in stack.StackConcept().features(world, None)
    concept = stack.StackConcept(stack.StackConfig(signed_finger_line=True))
    features = concept.features(world, None)
    assert {name: value.size for name, value in features.items()} == concept.feature_sizes()
    # The cube's nearest face is its x: turning the line back by 17.2 degrees lines it up.
    np.testing.assert_allclose(features['finger_line_yaw_pitch'] * 90, (-np.degrees(0.3), 0), atol=1e-9)
    # The cube yawed by 0.5 rad: now the line is 11.5 degrees short of its x, the other way.
    turned = helpers.synthetic_world(pinch_xmat=_yawed(0.3), cube_xmat=_yawed(0.5))
    np.testing.assert_allclose(concept.features(turned, None)['finger_line_yaw_pitch'] * 90,
                               (np.degrees(0.2), 0), atol=1e-9)
    env = tasks.load('stack', seed=0, signed_finger_line=True)
    assert env.observation_spec()['finger_line_yaw_pitch'].shape == (2,)


def test_stack_cube_pose_nearest_finger_line_is_a_state_option():
    # The finger line 80 degrees from world x, over a cube yawed by 0.2 rad: 68.5 degrees from its x,
    # 21.5 from its y, which the cube's pose then gives as its x: yaw 0.2 + pi / 2.
    world = helpers.synthetic_world(pinch_xmat=_yawed(np.radians(80)), cube_xmat=_yawed(0.2),
                                    cube_quat=[np.cos(0.1), 0., 0., np.sin(0.1)], cube_pos=[0.1, 0.2, 0.])
    plain = stack.StackConcept().features(world, None)['cube_pose']
    np.testing.assert_array_equal(plain, [0.1, 0.2, 0., np.cos(0.1), 0., 0., np.sin(0.1)])
    concept = stack.StackConcept(stack.StackConfig(cube_pose_nearest_finger_line=True))
    features = concept.features(world, None)
    half = (0.2 + np.pi / 2) / 2
    np.testing.assert_allclose(features['cube_pose'], [0.1, 0.2, 0., np.cos(half), 0., 0., np.sin(half)],
                               atol=1e-12)
    assert {name: value.size for name, value in features.items()} == concept.feature_sizes()
    assert concept.errors(world) == stack.StackConcept().errors(world)  # Rewards and terminals unchanged.


def test_lift_yaw_edge_starts_are_a_training_option():
    rng = np.random.RandomState(3)
    offsets = [lift._yaw_offset(lift.LiftConfig(start_yaw_edge_share=1.0), rng)  # pylint: disable=protected-access
               for _ in range(200)]
    limit = lift.LiftConfig().start_yaw_range
    assert all(0.7 * limit <= abs(offset) <= limit for offset in offsets)
    assert 0 < sum(offset > 0 for offset in offsets) < 200  # Both sides.
    # Off, the draw is the uniform one and nothing else, so seeds keep their starts.
    uniform = lift._yaw_offset(lift.LiftConfig(), np.random.RandomState(5))  # pylint: disable=protected-access
    assert uniform == np.random.RandomState(5).uniform(-1, 1) * limit
    a, b = tasks.load('lift', seed=4), tasks.load('lift', seed=4, start_yaw_edge_share=0.0)
    np.testing.assert_array_equal(a.reset().observation['joint_sin_cos'], b.reset().observation['joint_sin_cos'])
    with pytest.raises(ValueError, match=r'`start_yaw_edge_share` must be in \[0, 1\], got 1.5'):
        lift.LiftConfig(start_yaw_edge_share=1.5)


def test_starts_whose_ik_fails_are_drawn_again_and_counted_not_logged(caplog):
    env = tasks.load('lift', seed=0)
    with caplog.at_level('DEBUG'):
        redraws = []
        for _ in range(10):
            env.reset()
            redraws.append(env.start_redraws)
    assert redraws == [0, 0, 0, 0, 0, 0, 0, 1, 1, 2]  # Lift's starts at seed 0: resets 8 and 10 redrew.
    assert not [r for r in caplog.records if r.levelname in ('ERROR', 'WARNING')]  # Nor IK warnings.


def test_the_world_has_no_sensors_and_steps_as_one_with_the_arms_torque_sensors():
    """The arm's torque sensors are removed for speed: the physics they leave is the same, bit for bit."""
    with_sensors = world_module.World()
    for joint in with_sensors.arm.joints:  # As dm_control's JacoArm adds them, on the sites it keeps.
        site = joint.parent.find('site', joint.name + '_site')
        with_sensors.arm.mjcf_model.sensor.add('torque', site=site, name=joint.name + '_torque')
    physics = {name: mjcf.Physics.from_mjcf_model(world.arena.mjcf_model)
               for name, world in (('without', world_module.World()), ('with', with_sensors))}
    assert physics['without'].model.nsensor == 0 and physics['with'].model.nsensor == 6
    random_state = np.random.RandomState(0)
    for p in physics.values():
        p.data.qpos[:constants.NUM_ARM_JOINTS] = constants.HOME_ARM_QPOS
    for _ in range(50):
        ctrl = random_state.uniform(-1, 1, physics['with'].model.nu)
        for p in physics.values():
            p.data.ctrl[:] = ctrl
            p.step()
        np.testing.assert_array_equal(physics['without'].data.qpos, physics['with'].data.qpos)
        np.testing.assert_array_equal(physics['without'].data.qvel, physics['with'].data.qvel)
    assert np.any(physics['with'].data.sensordata != 0)  # The sensors ran beside the same physics.


def test_enabling_the_arms_torque_observable_says_its_sensors_are_gone():
    task = tasks.make_task('orient')
    task.observables['jaco_arm/joints_torque'].enabled = True
    with pytest.raises(ValueError, match="removes the arm's joint torque sensors"):
        composer.Environment(task).reset()
