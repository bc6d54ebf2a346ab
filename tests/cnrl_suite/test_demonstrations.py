"""A scripted concept's demonstrations (`cnrl_suite.demonstrations`) and its clone
(`cnrl_suite.training.cloning`): what is kept, the returns, and the clone's inputs."""

import jax
import numpy as np
import pytest

from agents.trpo import actor as trpo_actor
from agents.trpo import agent as trpo_agent
from agents.trpo import learning as trpo_learning
from agents.trpo import networks as trpo_networks
from cnrl_suite import demonstrations
from cnrl_suite import scripted
from cnrl_suite import training
from cnrl_suite.training import cloning
import tasks
from tasks.shared.concept import Outcome


def _two_episodes():
    return demonstrations.Demonstrations(
        observations=np.arange(8, dtype=np.float32).reshape(4, 2), actions=np.zeros((4, 1), np.float32),
        rewards=np.array([1., 2., 3., 5.], np.float32), steps=np.array([0, 1, 2, 0], np.int32), episodes_run=3)


def test_returns_are_discounted_to_each_episodes_end():
    recorded = _two_episodes()
    assert recorded.episodes == 2
    np.testing.assert_array_equal(recorded.episode_starts(), [0, 3])
    np.testing.assert_allclose(recorded.returns(0.5), [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3, 5])


def test_save_and_load_round_trip(tmp_path):
    recorded = _two_episodes()
    recorded.save(str(tmp_path / 'd.npz'))
    loaded = demonstrations.Demonstrations.load(str(tmp_path / 'd.npz'))
    for name in ('observations', 'actions', 'rewards', 'steps'):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(recorded, name))
    assert loaded.episodes_run == 3 and not list(tmp_path.glob('*.tmp*'))


def test_record_keeps_only_the_successful_episodes():
    environment = tasks.load('lift', seed=4)
    outcomes = []
    step = environment.step

    def counting_step(action):
        timestep = step(action)
        if timestep.last():
            outcomes.append(environment.task.outcome)
        return timestep

    environment.step = counting_step
    recorded = demonstrations.record(environment, scripted.ScriptedLift(), episodes=4)
    successes = sum(o is Outcome.SUCCESS for o in outcomes)
    assert len(outcomes) == 4 and successes >= 1 and recorded.episodes == successes
    assert recorded.episodes_run == 4 and recorded.steps[0] == 0
    size = sum(int(np.prod(s.shape)) for s in environment.observation_spec().values())
    assert recorded.observations.shape == (len(recorded.steps), size)
    assert recorded.actions.shape == (len(recorded.steps), 5)
    # Steps count up within each kept episode.
    ends = list(recorded.episode_starts()[1:]) + [len(recorded.steps)]
    for start, end in zip(recorded.episode_starts(), ends):
        np.testing.assert_array_equal(recorded.steps[start:end], np.arange(end - start))


class _Still:
    """Sends zero actions: Orient never reaches its goal."""

    def reset(self, world):
        del world  # Unused.

    def __call__(self, world):
        del world  # Unused.
        return np.zeros(6)


def test_record_refuses_a_demonstrator_that_never_succeeds():
    environment = tasks.load('orient', seed=0, step_limit=3)
    with pytest.raises(ValueError, match='succeeded in none of 2 episodes'):
        demonstrations.record(environment, _Still(), episodes=2)
    with pytest.raises(ValueError, match='`episodes` must be at least 1'):
        demonstrations.record(environment, _Still(), episodes=0)


def test_policy_actions_invert_the_actors_clip():
    environment = tasks.load('lift', seed=0)
    spec = environment.action_spec()
    rng = np.random.default_rng(0)
    inside = rng.uniform(spec.minimum, spec.maximum, size=(20, 5)).astype(np.float32)
    networks = trpo_networks.make_networks(35, 5)
    policy, _ = trpo_networks.init_params(networks, jax.random.PRNGKey(0))
    for scale in (False, True):
        actor = trpo_actor.TRPOActor(policy, None, environment.observation_spec(), spec, scale_actions=scale)
        mapped = cloning.policy_actions(inside, spec, scale)
        np.testing.assert_allclose(np.stack([actor.clip(a) for a in mapped]), inside, rtol=1e-5, atol=1e-6)
    outside = (spec.maximum * 3)[None]
    np.testing.assert_allclose(cloning.policy_actions(outside, spec, True), np.ones((1, 5)))


def test_time_left_is_what_the_trpo_value_function_sees():
    steps = np.array([0, 10, 49, 50, 60])
    np.testing.assert_allclose(trpo_agent.time_left(steps, 50), [[1.0], [0.8], [0.02], [0.0], [0.0]], rtol=1e-6)
    inputs = trpo_learning.LearnerInputs(*(np.zeros(5),) * 7)
    np.testing.assert_array_equal(trpo_agent.with_time_left(inputs, steps, 50).value_extras,
                                  trpo_agent.time_left(steps, 50))


def test_cloning_config_refuses_bad_fields_and_a_reused_folder(tmp_path):
    with pytest.raises(ValueError, match='concept'):
        training.ConceptCloningConfig('grasp_and_stack')
    with pytest.raises(ValueError, match='episodes'):
        training.ConceptCloningConfig('lift', episodes=0)
    with pytest.raises(ValueError, match='network_handoffs'):
        training.ConceptCloningConfig('lift', handoff_concepts='mixed')
    with pytest.raises(ValueError, match='unknown|no field|alpha_q'):
        training.ConceptCloningConfig('lift', task_overrides={'alpha_q': 1.0})
    (tmp_path / 'settings.json').write_text('{"concept": "stack"}')
    with pytest.raises(ValueError, match='holds a cloning run with'):
        training.clone_concept(training.ConceptCloningConfig('lift', episodes=1), out_dir=str(tmp_path))
