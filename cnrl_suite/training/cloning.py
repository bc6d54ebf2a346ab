"""Cloning a scripted concept into a TRPO policy: a learned concept that starts out acting as the
classical controller does, for `train_concept --init-from` to fine-tune.

    config = training.ConceptCloningConfig('lift', episodes=500, network_handoffs=1.0)
    result = training.clone_concept(config, trpo, out_dir='runs/clone-lift', seed=0)

The scripted controller (`cnrl_suite.scripted`) runs in the concept's task, from its own starts or
where the network hands the concept over; its successful episodes are the demonstrations
(`cnrl_suite.demonstrations`), and the TRPO networks are fitted to them (`agents.bc`). Outputs in the
run's folder: `demonstrations.npz`, `clone.npz` (a TRPO checkpoint of the given TRPO config) and
`clone.json` (settings, figures, and the clone's success in the task beside the demonstrator's). A
killed run started again records its demonstrations again unless they were saved, then fits the same
clone: every step is seeded.
"""

import dataclasses
import json
import os
import time
from typing import Any, Dict, Mapping, Optional

import jax
import jax.numpy as jnp
import numpy as np

from agents.bc import learning as bc_learning
from agents.trpo import actor as trpo_actor
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from cnrl_suite import demonstrations as demonstrations_lib
from cnrl_suite import evaluation
from cnrl_suite import learned
from cnrl_suite import scripted
from cnrl_suite import seeding
from cnrl_suite.training import concept as concept_training
from cnrl_suite.training import runs
from tasks.shared import configs

DEMONSTRATIONS_FILE = 'demonstrations.npz'
CLONE_FILE = 'clone.npz'
PROVENANCE_FILE = 'clone.json'


@dataclasses.dataclass(frozen=True)
class ConceptCloningConfig:
    """Which scripted concept is cloned, from how many episodes, starting where."""
    # One of `learned.CONTROL_CONCEPTS`.
    concept: str
    # Episodes the scripted controller runs; its successful ones are the demonstrations.
    episodes: int = 500
    # Fields of the task's config to change, as the clone will be fine-tuned with.
    task_overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    # Where the episodes start, as in `ConceptTrainingConfig`: this share where the two-level network
    # hands the concept over, the network's concepts from handoff_weights and handoff_concepts.
    network_handoffs: float = 0.0
    handoff_weights: Optional[str] = None
    handoff_concepts: str = 'learned'
    # Episodes of the clone's evaluation in the same task, without exploration.
    eval_episodes: int = 100
    # The fits' steps and learning rate.
    fit: bc_learning.CloningConfig = bc_learning.CloningConfig()

    FIELD_BOUNDS = dict(concept=configs.one_of(*learned.CONTROL_CONCEPTS), episodes=configs.COUNT,
                        network_handoffs=configs.UNIT_INTERVAL, eval_episodes=configs.COUNT)

    def __post_init__(self):
        configs.check_fields(self)
        self.training_config()  # Checks the task and hand-off fields as a training run would.

    def training_config(self) -> concept_training.ConceptTrainingConfig:
        """The training run whose task the demonstrations and the evaluation run in."""
        return concept_training.ConceptTrainingConfig(
            self.concept, steps=1, task_overrides=dict(self.task_overrides), workers=0,
            network_handoffs=self.network_handoffs, handoff_weights=self.handoff_weights,
            handoff_concepts=self.handoff_concepts)

    def settings(self, seed: int, trpo: trpo_config.TRPOConfig) -> dict:
        """What a run started again in the same folder must match."""
        settings = dict(concept=self.concept, seed=seed, episodes=self.episodes,
                        overrides=dict(self.task_overrides),
                        trpo_overrides=runs.changed_fields(trpo, trpo_config.TRPOConfig()),
                        fit=dataclasses.asdict(self.fit), eval_episodes=self.eval_episodes)
        if self.network_handoffs:
            settings.update(network_handoffs=self.network_handoffs, handoff_weights=self.handoff_weights,
                            handoff_concepts=self.handoff_concepts)
        return json.loads(json.dumps(settings))  # As stored: tuples as lists.


def policy_actions(actions: np.ndarray, action_spec, scale_actions: bool) -> np.ndarray:
    """Environment actions as the policy's mean would have to be to send them: clipped to the spec's
    bounds, and with `scale_actions` mapped linearly onto [-1, 1] (the inverse of `TRPOActor.clip`)."""
    low, high = action_spec.minimum, action_spec.maximum
    actions = np.clip(actions, low, high)
    if scale_actions:
        actions = (actions - (high + low) / 2) / ((high - low) / 2)
    return actions.astype(np.float32)


def _record(config: ConceptCloningConfig, factory, out_dir: str, seed: int) -> demonstrations_lib.Demonstrations:
    path = os.path.join(out_dir, DEMONSTRATIONS_FILE)
    if os.path.exists(path):
        return demonstrations_lib.Demonstrations.load(path)
    environment = factory(seed=seeding.derive(seed, 'environment'))
    try:
        recorded = demonstrations_lib.record(environment, scripted.CONTROLLERS[config.concept](), config.episodes)
    finally:
        environment.close()
    recorded.save(path)
    return recorded


def clone_concept(config: ConceptCloningConfig, trpo: Optional[trpo_config.TRPOConfig] = None,
                  out_dir: str = 'runs/clone', seed: int = 0, command: Optional[str] = None) -> Dict[str, Any]:
    """Records the demonstrations, fits a TRPO agent of config `trpo` to them, evaluates it, and
    writes `clone.npz` and `clone.json` into `out_dir`; returns what `clone.json` holds.

    Raises:
      ValueError: `out_dir` holds a run with other settings, or the demonstrator never succeeded.
    """
    started = time.perf_counter()
    trpo = trpo if trpo is not None else trpo_config.TRPOConfig()
    settings = config.settings(seed, trpo)
    settings_path = os.path.join(out_dir, 'settings.json')
    stored = runs.read_json(settings_path) if os.path.exists(settings_path) else settings
    if stored != settings:
        raise ValueError(f'{out_dir} holds a cloning run with {stored}, not {settings}; use another output folder')
    os.makedirs(out_dir, exist_ok=True)
    runs.write_json_atomically(settings_path, settings)
    factory = config.training_config().environment_factory(training=False)
    recorded = _record(config, factory, out_dir, seed)
    agent = trpo_agent.TRPO(factory, trpo, seed=seed, num_workers=0)
    try:
        if agent.normalizer is not None:
            agent.normalizer.update(recorded.observations)
        (normalizer,) = agent.get_variables(['normalizer'])
        demonstrations = bc_learning.Demonstrations(
            observations=trpo_actor.normalize_or_cast(recorded.observations, normalizer),
            actions=policy_actions(recorded.actions, agent.environment_spec.actions, trpo.scale_actions),
            returns=recorded.returns(trpo.discount),
            value_extras=trpo_agent.time_left(recorded.steps, trpo.value_time_limit) if trpo.value_time_limit else None)
        state = agent.learner.state
        policy, value, fit = bc_learning.clone(agent.networks, state.policy_params, state.value_params,
                                               demonstrations, config.fit, seed=seeding.derive(seed, 'agent'))
        agent.learner.state = state._replace(policy_params=jax.tree.map(jnp.asarray, policy),
                                             value_params=jax.tree.map(jnp.asarray, value))
        agent.save(os.path.join(out_dir, CLONE_FILE))
        eval_seed = seeding.derive(seed, 'evaluation')
        measured = evaluation.evaluate_concept(agent.actor(deterministic=True), config.concept,
                                               config.eval_episodes, eval_seed,
                                               environment=factory(seed=eval_seed))
    finally:
        agent.close()
    provenance = dict(
        concept=config.concept, commands=[command or f'clone_concept({config!r}, seed={seed})'],
        settings=settings, overrides=dict(config.task_overrides),
        demonstrations=dict(episodes_run=recorded.episodes_run, successful_episodes=recorded.episodes,
                            steps=len(recorded.steps),
                            demonstrator_success_rate=recorded.episodes / recorded.episodes_run),
        fit={k: round(v, 6) for k, v in fit.items()},
        evaluation=dict(episodes=config.eval_episodes, seed=eval_seed, success_rate=measured.success_rate,
                        outcomes=measured.outcomes, mean_return=round(measured.mean_return, 3)),
        wall_seconds=round(time.perf_counter() - started, 1))
    runs.write_json_atomically(os.path.join(out_dir, PROVENANCE_FILE), provenance)
    return provenance
