"""The JACO grasp-and-stack tasks as dm_env benchmarks: `tasks.load('orient', seed=0)`."""

import os
import sys

# Headless Linux renders with EGL (Mesa's software EGL where there is no GPU) unless MUJOCO_GL says
# otherwise; set before MuJoCo and dm_control are imported, which pick their backend then (GLFW, their
# default, warns and fails without a display).
if (sys.platform.startswith('linux') and 'MUJOCO_GL' not in os.environ
        and not os.environ.get('DISPLAY') and not os.environ.get('WAYLAND_DISPLAY')):
    os.environ['MUJOCO_GL'] = 'egl'

# pylint: disable=g-import-not-at-top,wrong-import-position

from typing import Callable, NamedTuple, Type

import numpy as np

from tasks import grasp_and_stack
from tasks import lift
from tasks import orient
from tasks import stack
from tasks.shared import concept_task
from tasks.shared import configs
from tasks.shared import environment
from tasks.shared import world as world_module
from tasks.shared.concept import Outcome  # Re-exported: `tasks.Outcome`.  # pylint: disable=unused-import



class TaskEntry(NamedTuple):
    """What builds one task: its config, its concept definition and where its episodes start."""
    config_class: Type
    definition_class: Type
    start_state: Callable  # start_state(config) -> a composer initializer of the episode's start.
    observe_world_state: bool = False  # Also observe the whole world state (the full task's selectors).


_REGISTRY = {
    'orient': TaskEntry(orient.OrientConfig, orient.OrientConcept, orient.start_state),
    'lift': TaskEntry(lift.LiftConfig, lift.LiftConcept, lift.start_state),
    'stack': TaskEntry(stack.StackConfig, stack.StackConcept, stack.start_state),
    'grasp_and_stack': TaskEntry(grasp_and_stack.GraspAndStackConfig, grasp_and_stack.GraspAndStackConcept,
                                 grasp_and_stack.start_state, observe_world_state=True),
}
TASKS = tuple(_REGISTRY)


def make_config(name: str, **overrides):
    """The frozen config of task `name` with `overrides` applied, rejecting unknown names and fields."""
    if name not in _REGISTRY:
        raise ValueError(f'unknown task {name!r}; valid tasks are {", ".join(TASKS)}')
    return configs.with_overrides(_REGISTRY[name].config_class, overrides)


def make_definition(name: str, **overrides):
    """The concept definition of task `name`: what a concept network uses for that concept."""
    config = make_config(name, **overrides)
    return _REGISTRY[name].definition_class(config)


def make_task(name: str, **overrides) -> concept_task.ConceptTask:
    """The composer task `name`, built on a fresh world."""
    config = make_config(name, **overrides)
    entry = _REGISTRY[name]
    return concept_task.ConceptTask(entry.definition_class(config), world_module.World(),
                                    entry.start_state(config), observe_world_state=entry.observe_world_state)


def load(name: str, seed=None, **overrides) -> environment.FastEnvironment:
    """Loads task `name` as a dm_env environment.

    Args:
      name: one of `TASKS`.
      seed: an int seed in [0, 2**32), a `np.random.RandomState`, or None for a random seed.
      **overrides: fields of the task's config to change, e.g. `lift_height=0.08`.
    """
    if seed is not None and not isinstance(seed, np.random.RandomState):
        seed = configs.check_seed(seed)
    return environment.FastEnvironment(make_task(name, **overrides), random_state=seed)
