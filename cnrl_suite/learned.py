"""Learned policies inside concept networks: DQN selectors and TRPO control concepts.

Both act in numpy from a copy of the agent's parameters (a jitted forward pass costs about 55 us
against about 5 us in numpy for these small MLPs, and acting happens every step).
"""

import dataclasses
import hashlib
import json
import os
from typing import Optional

from dm_env import specs
import numpy as np

from agents import checkpointing
from agents import core
from agents.dqn import actor as dqn_actor
from agents.dqn import agent as dqn_agent
from agents.trpo import actor as trpo_actor
from agents.trpo import agent as trpo_agent
from cnrl_suite import concepts
from cnrl_suite import hierarchy
import tasks
from tasks.shared import assets

# The control concepts that ship learned weights, `<name>.npz` each.
CONTROL_CONCEPTS = ('orient', 'lift', 'stack')
# Shipped concept weights and their provenance; CNRL_WEIGHTS_DIR points elsewhere.
WEIGHTS_DIR = os.environ.get('CNRL_WEIGHTS_DIR', os.path.join(assets.ASSETS_DIR, 'weights'))


class DQNSelectorPolicy:
    """A selector policy acting greedily (or epsilon-greedily) on a DQN's Q-values, legal children only."""

    def __init__(self, agent, epsilon: float = 0.0, seed: int = 0):
        self._agent = agent
        self._actor = agent.evaluation_actor(seed=seed)
        self._epsilon = epsilon
        self._rng = np.random.default_rng(seed)
        self.num_actions = agent.num_actions

    def refresh(self):
        """Copies the agent's latest parameters (call after training updates)."""
        self._actor.update()

    def select(self, state, legal_actions, world=None):
        del world  # Unused.
        observation = {'state': state, 'legal_actions': legal_actions}
        q_values = self._actor.q_values(observation)
        choice = dqn_actor.epsilon_greedy(q_values, legal_actions, self._epsilon, self._rng)
        return choice, q_values


class TRPOConceptPolicy:
    """A TRPO policy's mean action, from a checkpoint, for a concept's state vector."""

    def __init__(self, actor, observation_size: int, action_spec):
        self._actor = actor
        self.observation_spec = specs.Array((observation_size,), np.float64, 'state')
        self.action_spec = action_spec

    def reset(self, world):
        del world  # Unused: the policy is memoryless.

    def __call__(self, state):
        return self._actor.select_action(state)


def dqn_selector_policies(checkpoints, network_name: str, concept_source: str,
                          invalid_child: str = 'mask', weights_dir: Optional[str] = None,
                          recovery: bool = False) -> dict:
    """`library.build` keyword arguments that give each selector in `checkpoints` ({name: path}) the
    greedy DQN policy of its `train_selector` checkpoint; selectors left out (or None) keep their rules.

    Raises:
      ValueError: the network has no such selector.
      agents.checkpointing.CheckpointError: a checkpoint is missing, corrupt or for another selector.
    """
    from cnrl_suite import library  # pylint: disable=g-import-not-at-top  (library imports this lazily)
    given = {selector: path for selector, path in checkpoints.items() if path}
    keywords = {selector: library.policy_keyword(network_name, selector) for selector in given}
    if not given:
        return {}
    if library.ROOT in given:
        _check_recovery(given[library.ROOT], recovery)
    # One network serves every selector's specs: building it loads the concepts and an environment.
    network = library.build(network_name, concept_source, invalid_child=invalid_child, weights_dir=weights_dir,
                            recovery=recovery)
    loop = hierarchy.HierarchicalLoop(network, keep_trace=False)
    return {keywords[selector]: DQNSelectorPolicy(dqn_agent.DQN.from_checkpoint(
        path, hierarchy.SelectorEnvironment(loop, selector))) for selector, path in given.items()}


def _check_recovery(path: str, recovery: bool) -> None:
    """Raises CheckpointError where a root was trained with Release and Restack among its children
    (`train_selector --recovery`) and is deployed without them, or the other way round: its number of
    actions differs."""
    state = checkpointing.run_state(path) or {}
    trained = bool(state.get('settings', {}).get('recovery', False))
    if trained != recovery:
        raise checkpointing.CheckpointError(
            path, 'a root trained with Release and Restack (train_selector --recovery) runs only in a network '
                  'with them: '
                  f'{"add" if trained else "drop"} --recovery (recovery=True in library.build)')


def load_trpo_actor(path: str, concept: str, overrides=None) -> trpo_actor.TRPOActor:
    """The deterministic actor of TRPO checkpoint `path`, trained in task `concept` with config
    `overrides` (the task, built once, gives the specs the checkpoint must match)."""
    environment = tasks.load(concept, **(overrides or {}))
    try:
        environment_spec = core.make_environment_spec(environment)
    finally:
        environment.close()
    return trpo_agent.actor_from_checkpoint(path, environment_spec, deterministic=True)


# Policies loaded in this process: (file, its mtime and size, concept, task config) -> TRPOConceptPolicy.
_LOADED_POLICIES = {}


def load_trpo_policy(path: str, definition) -> TRPOConceptPolicy:
    """The deterministic policy of a TRPO checkpoint trained in `definition`'s task.

    Loaded once per process for each checkpoint file and task config, and again when the file changes:
    loading builds the task for its specs, and every network built over the concept asks for it. The
    policy is memoryless, so networks share it.
    """
    if not os.path.exists(path):
        return _load_trpo_policy(path, definition)  # Raises the checkpoint's own error.
    stat = os.stat(path)
    key = (os.path.realpath(path), stat.st_mtime_ns, stat.st_size, definition.name,
           repr(dataclasses.asdict(definition.config)))
    if key not in _LOADED_POLICIES:
        _LOADED_POLICIES[key] = _load_trpo_policy(path, definition)
    return _LOADED_POLICIES[key]


def _load_trpo_policy(path: str, definition) -> TRPOConceptPolicy:
    # The task only supplies specs here; built with the definition's config, as state options change them.
    actor = load_trpo_actor(path, definition.name, dataclasses.asdict(definition.config))
    size = sum(definition.feature_sizes().values())
    return TRPOConceptPolicy(actor, size, definition.action_spec())


def weights_digests(weights_dir: str = WEIGHTS_DIR) -> dict:
    """{concept: the first 16 hex digits of its `.npz`'s sha256} for the weights in `weights_dir`.

    A result records these so that it names the exact weights it came from: CNRL_WEIGHTS_DIR can point
    anywhere, and shipped weights get replaced.
    """
    digests = {}
    for name in CONTROL_CONCEPTS:
        path = os.path.join(weights_dir, f'{name}.npz')
        if os.path.exists(path):
            with open(path, 'rb') as f:
                digests[name] = hashlib.file_digest(f, 'sha256').hexdigest()[:16]
    return digests


def trained_overrides(weights_dir: str, name: str) -> dict:
    """The task-config changes a shipped concept was trained with (`"overrides"` in `<name>.json`).

    A concept runs in a network with the definition it was trained in: the same terminals, so that its
    validity region is the one it learned to stay inside.
    """
    path = os.path.join(weights_dir, f'{name}.json')
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        try:
            provenance = json.load(f)
        except json.JSONDecodeError as e:
            raise ValueError(f'{path} is corrupt ({e})') from e
    return dict(provenance.get('overrides', {}))


def learned_control_concepts(weights_dir: str = WEIGHTS_DIR, fallback=None):
    """Orient, Lift and Stack with the TRPO weights shipped in `assets/weights/`.

    Args:
      weights_dir: where `<concept>.npz` checkpoints are.
      fallback: optional {name: ControlConcept} used where no weights are shipped (the `mixed` source);
        without it a missing checkpoint is an error that says how to train one.
    """
    out = []
    for name in CONTROL_CONCEPTS:
        path = os.path.join(weights_dir, f'{name}.npz')
        definition = tasks.make_definition(name, **trained_overrides(weights_dir, name))
        if os.path.exists(path):
            out.append(concepts.ControlConcept(definition, load_trpo_policy(path, definition), kind='learned'))
        elif fallback is not None:
            out.append(fallback[definition.name])
        else:
            raise FileNotFoundError(
                f'no trained weights for concept {definition.name!r} at {path}; train them with '
                f'`python -m launch.train_concept --concept {definition.name}`, or use --concepts '
                f'scripted, or --concepts mixed (learned where shipped, scripted elsewhere)')
    return out
