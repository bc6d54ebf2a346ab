"""Control and selector concepts: the nodes of a concept network.

Every node carries a `ConceptDefinition` (tasks/shared/concept.py): the same object its training task
uses, so reward, success, validity and step limit mean in the network exactly what they meant in
training. A control concept adds a policy between a state transform and an action transform; a
selector adds a policy that picks one of its children.
"""

from typing import Any, Callable, Optional, Protocol, Sequence

import numpy as np

from cnrl_suite import transforms as transforms_module
from cnrl_suite import validity as validity_module
from tasks.shared import concept as concept_module


class ControlPolicy(Protocol):
    """A control concept's policy: concept state in, concept action out.

    `reset(world)` is called when the concept is activated (classical controllers plan there);
    learned policies may ignore it. Optional `observation_spec` / `action_spec` attributes let the
    network check that the policy fits its transforms.
    """

    def reset(self, world) -> None: ...

    def __call__(self, state) -> np.ndarray: ...


class SelectorPolicy(Protocol):
    """A selector's policy: returns (child index, per-child scores) given the selector's state.

    `legal_actions` is a 0/1 float vector over children; a policy must pick a legal child. `world` is
    the full world state, for rule-based selectors; learned selectors ignore it.
    """
    num_actions: int

    def select(self, state: np.ndarray, legal_actions: np.ndarray, world=None) -> tuple: ...


class ControlConcept:
    """A policy wrapped in its state transform, action transform, validity region and definition."""

    is_selector = False

    def __init__(self, definition: concept_module.ConceptDefinition, policy: ControlPolicy,
                 name: Optional[str] = None,
                 state_transform: Optional[transforms_module.Transformation] = None,
                 action_transform: Optional[transforms_module.Transformation] = None,
                 validity: Optional[validity_module.ValidityRegion] = None,
                 kind: str = 'learned'):
        self.name = name or definition.name
        self.definition = definition
        self.policy = policy
        self.state_transform = state_transform or transforms_module.concept_state(definition)
        self.action_transform = action_transform or transforms_module.concept_action(definition)
        self.validity = validity or validity_module.ValidityRegion(definition)
        self.kind = kind  # 'learned', 'classical' or 'scripted': what the timeline shows.

    @property
    def children(self):
        return ()

    @property
    def step_limit(self) -> int:
        return self.definition.step_limit

    def begin(self, world):
        context = self.definition.begin(world)
        reset = getattr(self.policy, 'reset', None)
        if reset is not None:
            reset(world)
        return context

    def act(self, world, context) -> np.ndarray:
        """Nine joint velocities for `world`: state transform, policy, action transform."""
        state = self.state_transform(world, context)
        return self.action_transform(self.policy(state))

    def __repr__(self):
        return f'ControlConcept({self.name!r}, {self.kind})'


def looking_like(node: ControlConcept) -> dict:
    """`ControlConcept` arguments that make a new concept look like `node` (its definition, policy, name,
    transforms, region and kind): for a concept that wraps another and acts differently."""
    return dict(definition=node.definition, policy=node.policy, name=node.name,
                state_transform=node.state_transform, action_transform=node.action_transform,
                validity=node.validity, kind=node.kind)


class RuleSelector:
    """A selector policy given by a rule over the world state: for tests, baselines and scripts.

    `rule(world, legal_actions)` returns a child index; scores are one-hot on the choice.
    """

    def __init__(self, rule: Callable[[Any, np.ndarray], int], num_actions: int):
        self._rule = rule
        self.num_actions = num_actions

    def select(self, state, legal_actions, world=None):
        del state  # Unused: the rule reads the world.
        choice = int(self._rule(world, legal_actions))
        scores = np.zeros(self.num_actions)
        scores[choice] = 1.0
        return choice, scores


class SelectorConcept:
    """Picks one child at a time; the child runs until it ends, then the selector picks again.

    Children whose validity region excludes the current state are masked out of the choice
    (`invalid_child='mask'`, the default), or, as in the paper, may be chosen but answer with one
    no-op step (`invalid_child='noop'`) so that the selector learns not to choose them.
    """

    is_selector = True

    def __init__(self, definition: concept_module.ConceptDefinition, children: Sequence[str],
                 policy: Optional[SelectorPolicy] = None, name: Optional[str] = None,
                 state_transform: Optional[transforms_module.Transformation] = None,
                 validity: Optional[validity_module.ValidityRegion] = None,
                 invalid_child: str = 'mask'):
        if invalid_child not in ('mask', 'noop'):
            raise ValueError(f'`invalid_child` must be "mask" or "noop": got {invalid_child!r}')
        if isinstance(children, str) or not all(isinstance(c, str) for c in children):
            raise ValueError(f'`children` must be a sequence of concept names, got {children!r}')
        if not children or len(set(children)) != len(children):
            raise ValueError(f'`children` must name at least one concept, each once, got {children!r}')
        self.name = name or definition.name
        self.definition = definition
        self.children = tuple(children)
        self.policy = policy
        self.state_transform = state_transform or transforms_module.concept_state(definition)
        self.validity = validity or validity_module.ValidityRegion(definition)
        self.invalid_child = invalid_child
        self.kind = 'selector'

    @property
    def num_children(self) -> int:
        return len(self.children)

    @property
    def step_limit(self) -> int:
        return self.definition.step_limit

    def begin(self, world):
        return self.definition.begin(world)

    def state(self, world, context) -> np.ndarray:
        return self.state_transform(world, context)

    def __repr__(self):
        return f'SelectorConcept({self.name!r}, children={list(self.children)})'
