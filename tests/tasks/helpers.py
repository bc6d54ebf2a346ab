"""Constructed states for task tests."""

import numpy as np

from tasks.shared import initializers
from tasks.shared import world as world_module


def synthetic_world(**fields) -> world_module.WorldState:
    """A WorldState with identity frames, zero vectors and no contacts, but for `fields`."""
    values = {}
    for name, size in world_module.WORLD_STATE_SIZES.items():
        if name.endswith('xmat'):
            values[name] = np.eye(3).reshape(-1)
        elif name.endswith('quat'):
            values[name] = np.array([1., 0., 0., 0.])
        else:
            values[name] = np.zeros(size)
    for name, value in fields.items():
        values[name] = np.asarray(value, dtype=np.float64)
    return world_module.WorldState(**values)


def move_prism(env, pos, quat=(1., 0., 0., 0.)):
    """Teleports the prism to rest at `pos` with orientation `quat`."""
    indices = env.task.world.indices
    initializers.set_free_body(env.physics, indices['prism_qpos'], indices['prism_qvel'], pos, quat)
    env.physics.forward()


def move_cube(env, pos, quat=(1., 0., 0., 0.)):
    indices = env.task.world.indices
    initializers.set_free_body(env.physics, indices['cube_qpos'], indices['cube_qvel'], pos, quat)
    env.physics.forward()


def zero_action(env):
    return np.zeros(env.action_spec().shape)
