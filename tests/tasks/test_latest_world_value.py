"""The value kept for the latest world state: features, reward and terminals share one computation."""

import numpy as np
import pytest

import tasks
from tasks.shared import concept
from tests.tasks import helpers


def test_a_value_is_computed_once_per_world_state_and_again_for_another():
    seen = []
    value = concept.LatestWorldValue(lambda world: seen.append(world) or len(seen))
    first, equal = helpers.synthetic_world(), helpers.synthetic_world()  # Equal arrays, two states.
    assert (value(first), value(first)) == (1, 1)
    assert value(equal) == 2
    assert value(first) == 3  # Only the latest state's value is kept.
    assert [w is first for w in seen] == [True, False, True]


def test_orient_and_the_full_task_answer_for_the_state_they_are_given():
    orient, full = tasks.make_definition('orient'), tasks.make_definition('grasp_and_stack')
    staged = helpers.synthetic_world(pinch_pos=np.array([0.0, 0.0, full.config.stage1_height]))
    away = helpers.synthetic_world(pinch_pos=np.array([0.0, 0.0, full.config.stage1_height + 0.3]))
    distance_to_goal = lambda world: orient.errors(world)[0]
    goal_height = orient.config.pre_grasp_height
    assert [full.stage(w) for w in (staged, away, staged)] == [1, 0, 1]
    assert [distance_to_goal(w) for w in (staged, away, staged)] == pytest.approx(
        [full.config.stage1_height - goal_height, full.config.stage1_height + 0.3 - goal_height,
         full.config.stage1_height - goal_height])
