"""Measured ends: each failure terminal comes with the quantity that crossed its limit."""

import numpy as np
import pytest

from cnrl_suite import staging
import tasks
from tasks import grasp
from tasks import grasp_and_stack
from tasks import stack
from tasks.shared import concept
from tasks.shared import world as world_module
from tests.tasks import helpers

Outcome = concept.Outcome


def _tilted_xmat(degrees):
    a = np.radians(degrees)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]).reshape(-1)


def test_a_measurement_reads_as_its_quantity_against_its_limit():
    tipped = concept.Measurement('tilt', 17.24, '>', 15, 'degrees')
    assert str(tipped) == 'tilt 17.2 degrees > 15 degrees'
    assert tipped.holds
    assert not concept.Measurement('steps', 59, '>=', 60).holds
    assert concept.Measurement('steps', 60, '>=', 60).holds
    assert concept.explain(Outcome.PRISM_TIPPED, (tipped,)) == 'prism_tipped: tilt 17.2 degrees > 15 degrees'
    assert concept.explain(Outcome.SUCCESS) == 'success'
    with pytest.raises(ValueError, match="`relation` must be one of"):
        concept.Measurement('tilt', 1.0, '=>', 2.0)


def test_grasp_measures_the_tilt_that_tipped_the_prism():
    definition = grasp.GraspConcept()
    world = helpers.synthetic_world(prism_xmat=_tilted_xmat(20.0), pinch_pos=[0., 0., 0.1])
    assert definition.failure(world, {}) is Outcome.PRISM_TIPPED
    (measured,) = definition.measure(Outcome.PRISM_TIPPED, world, {})
    assert str(measured) == f'tilt 20 degrees > {definition.config.tip_limit:g} degrees'


def test_stack_and_staging_2_measure_the_prism_touching_the_table():
    contacts = np.zeros(world_module.WORLD_STATE_SIZES['contacts'])
    contacts[world_module.CONTACT_PRISM_TABLE] = 1.0
    world = helpers.synthetic_world(contacts=contacts)
    for definition in (stack.StackConcept(), staging.Staging2Concept()):
        assert definition.failure(world, {}) is Outcome.PRISM_TOUCHED_TABLE
        assert [str(m) for m in definition.measure(Outcome.PRISM_TOUCHED_TABLE, world, {})] == [
            'prism-table contacts 1 > 0']


def test_the_full_task_measures_the_prism_leaving_the_workspace():
    definition = grasp_and_stack.GraspAndStackConcept()
    world = helpers.synthetic_world(prism_pos=[0.0, 0.0, -0.06])
    assert definition.failure(world, {}) is Outcome.PRISM_OFF_TABLE
    assert [str(m) for m in definition.measure(Outcome.PRISM_OFF_TABLE, world, {})] == [
        'prism height -0.06 m < -0.05 m']


@pytest.mark.parametrize('name', ['orient', 'lift', 'stack'])
def test_every_failure_of_random_actions_is_measured_across_its_limit(name):
    env = tasks.load(name, seed=3)
    definition, random_state = env.task.definition, np.random.RandomState(3)
    spec = env.action_spec()
    failures = []
    for _ in range(20):
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(random_state.uniform(spec.minimum, spec.maximum))
        outcome = env.task.outcome
        if outcome.is_failure:
            measured = definition.measure(outcome, env.task.world_state, env.task.context)
            failures.append(outcome)
            assert measured and all(m.holds for m in measured), (outcome, [str(m) for m in measured])
    assert failures, f'no failure in 20 random {name} episodes'
