"""Transformation concepts: state and action transforms with specs, composable into chains.

A transform may be hard-coded (a Python function), pre-trained or learned (any callable, for example a
network's forward pass); what the network checks is that each one's output spec fits the input spec of
what it feeds.
"""

from typing import Any, Callable

from dm_env import specs
import numpy as np

from cnrl_suite import errors
from tasks.shared import constants
from tasks.shared import world as world_module

# The input every state transform starts from: one control step's world snapshot.
WORLD_STATE_SPEC = specs.Array(shape=(world_module.WORLD_STATE_SIZE,), dtype=np.float64,
                               name='world_state')
# What every action transform ends in: the nine target joint velocities.
JOINT_VELOCITIES_SPEC = specs.Array(shape=(constants.NUM_JOINTS,), dtype=np.float64,
                                    name='joint_velocities')


def specs_compatible(produced, expected) -> bool:
    """Whether a value of spec `produced` can be fed where `expected` is wanted (shape and dtype)."""
    return (tuple(produced.shape) == tuple(expected.shape)
            and np.dtype(produced.dtype) == np.dtype(expected.dtype))


def describe(spec) -> str:
    return f'{spec.name or "array"}{tuple(spec.shape)} {np.dtype(spec.dtype).name}'


class Transformation:
    """A named function from one spec to another."""

    def __init__(self, name: str, function: Callable[..., Any], input_spec, output_spec):
        self.name = name
        self._function = function
        self.input_spec = input_spec
        self.output_spec = output_spec

    def __call__(self, *args):
        return self._function(*args)

    def then(self, other: 'Transformation') -> 'Transformation':
        """This transform followed by `other`; raises SpecMismatchError if they do not fit."""
        if not specs_compatible(self.output_spec, other.input_spec):
            raise errors.SpecMismatchError(
                f'transform {self.name!r} produces {describe(self.output_spec)} but {other.name!r} expects '
                f'{describe(other.input_spec)}')
        first, second = self._function, other._function
        return Transformation(f'{self.name}>{other.name}', lambda *args: second(first(*args)),
                              self.input_spec, other.output_spec)

    def __repr__(self):
        return f'Transformation({self.name!r}: {describe(self.input_spec)} -> {describe(self.output_spec)})'


def concept_state(definition) -> Transformation:
    """The hard-coded state transform of a concept definition: world state (and context) to its Table 1
    vector."""
    size = sum(definition.feature_sizes().values())
    return Transformation(f'{definition.name}_state', definition.state, WORLD_STATE_SPEC,
                          specs.Array((size,), np.float64, f'{definition.name}_state'))


def concept_action(definition) -> Transformation:
    """The hard-coded action transform of a concept definition: its Table 2 action to nine velocities,
    adding the joints it does not command."""
    return Transformation(f'{definition.name}_action', definition.joint_velocities,
                          definition.action_spec(), JOINT_VELOCITIES_SPEC)


def concept_action_with_grip(definition, finger_command: float) -> Transformation:
    """`concept_action(definition)` with the fingers closing at `finger_command` instead of the
    definition's own command: a network holding the prism firmer than the concept's task did, with the
    concept's policy as it was trained. For concepts whose policies command no finger."""
    fingers = slice(constants.NUM_ARM_JOINTS, constants.NUM_JOINTS)
    if any(joint >= constants.NUM_ARM_JOINTS for joint in definition.controlled_joints):
        raise ValueError(f'{definition.name} commands its fingers itself; its grip cannot be replaced')
    if not abs(finger_command) <= constants.FINGER_VELOCITY_LIMIT:
        raise ValueError(f'finger_command must be within +-{constants.FINGER_VELOCITY_LIMIT} rad/s, got '
                         f'{finger_command}')

    def with_grip(action):
        velocities = definition.joint_velocities(action)
        velocities[fingers] = finger_command
        return velocities
    return Transformation(f'{definition.name}_action_with_grip', with_grip, definition.action_spec(),
                          JOINT_VELOCITIES_SPEC)


def world_passthrough(name: str) -> Transformation:
    """Hands the whole world state to a controller that computes from it (classical concepts)."""
    return Transformation(f'{name}_world', lambda world, context: world, WORLD_STATE_SPEC,
                          WORLD_STATE_SPEC)
