"""Going round the concepts: each fine-tuned inside the network, kept only if the network does better.

    from cnrl_suite.training import in_network

    in_network.InNetworkTraining('runs/in-network', in_network.InNetworkConfig(rounds=2), seed=0).run()

A concept trained in its own task meets other states in the network, and retraining one moves the
hand-offs of the next. Here each concept in turn trains from its current weights on the network's live
hand-offs (`cnrl_suite.handoff_starts`: every other concept frozen, its samples its own activations in
the network), is shipped into a candidate copy of the weights, and the whole network (fixed rules,
masks) is evaluated on `network_episodes` episodes at `network_seed`. The candidate replaces the
weights only if it succeeds in more of them; a round in which no concept was kept ends the run: the
network's success has stopped moving.

`DIR/weights/` holds the weights kept so far (first a copy of `start_weights`), `DIR/runs/` each
concept's training run and `DIR/candidates/` the shipped candidates; `DIR/in_network.json` records the
starting network's evaluation and every step, written atomically, so that a run started again skips
the steps it finished and resumes the running one from its training checkpoint.
"""

import dataclasses
import os
from typing import Any, Mapping, Optional, Tuple

from cnrl_suite import evaluation
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import seeding
from cnrl_suite import successor_bonus
from cnrl_suite.training import concept as concept_training
from cnrl_suite.training import runs
from cnrl_suite.training import shipping
from tasks.shared import configs

STATE_FILE = 'in_network.json'


@dataclasses.dataclass(frozen=True)
class InNetworkConfig:
    """The order of the concepts, the budget of each step and how the network is judged."""
    # The concepts trained, in turn, each round.
    concepts: Tuple[str, ...] = ('stack', 'lift', 'orient')
    # Rounds at most (a round that keeps no concept ends the run sooner).
    rounds: int = 2
    # TRPO samples each concept trains for in a step, and the share of its resets from the network.
    steps: int = 300_000
    handoff_share: float = 1.0
    # The concepts of the network that hands over in training: 'learned' (the weights being tuned) or, as
    # a tiny test run does over untrained weights, 'scripted'. The deciding evaluation is always learned.
    handoff_concepts: str = 'learned'
    # Its training evaluations (on the same starts): updates between them and episodes.
    eval_every: int = 25
    eval_episodes: int = 50
    # The network's evaluation that decides whether a step is kept: episodes and seed.
    network_episodes: int = 1000
    network_seed: int = 3000
    # Episodes of each candidate's evaluation in its own task, written into its `.json` as shipping does.
    ship_episodes: int = 100
    # The weights the first round starts from.
    start_weights: str = learned.WEIGHTS_DIR
    # Rollout workers of each training step (None: one per core).
    workers: Optional[int] = None
    # Reward at a training episode's success from which the network goes on to complete the full task
    # (`ConceptTrainingConfig.successor_bonus`); 0: none. Stack, whose success ends the task, trains
    # without it.
    successor_bonus: float = 0.0
    # Task config changes a concept trains with from this run on, over those it was trained with
    # ({concept: {field: value}}, e.g. a reward term); the concept ships with them. Empty: none.
    task_changes: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)

    FIELD_BOUNDS = dict(
        rounds=configs.COUNT, steps=configs.COUNT, handoff_share=configs.Bound(0.0, 1.0, low_open=True),
        eval_every=configs.COUNT, eval_episodes=configs.COUNT, network_episodes=configs.COUNT,
        network_seed=configs.Bound(0, configs.SEED_LIMIT, high_open=True), ship_episodes=configs.COUNT,
        workers=configs.at_least(0), successor_bonus=configs.NON_NEGATIVE,
        handoff_concepts=configs.one_of(*library.CONCEPT_SOURCES))

    def __post_init__(self):
        configs.check_fields(self)
        unknown = [c for c in self.concepts if c not in learned.CONTROL_CONCEPTS]
        if not self.concepts or unknown or len(set(self.concepts)) != len(self.concepts):
            raise ValueError(f'concepts must name each of {learned.CONTROL_CONCEPTS} at most once, got '
                             f'{self.concepts!r}')
        unchanged = sorted(set(self.task_changes) - set(self.concepts))
        if unchanged:
            raise ValueError(f'task_changes name {unchanged!r}, which this run does not train ({self.concepts!r})')
        for name in self.concepts:
            if not os.path.exists(os.path.join(self.start_weights, f'{name}.npz')):
                raise ValueError(f'{self.start_weights} holds no {name}.npz to start {name} from')

    def settings(self, seed: int) -> dict:
        """What a resume must match (the workers may differ). A field at its default where it was added
        later (no successor bonus, learned hand-offs, no task changes) is left out, so that runs from
        before those fields existed still resume."""
        fields = dataclasses.asdict(self)
        del fields['workers']
        if not self.successor_bonus:
            del fields['successor_bonus']
        if self.handoff_concepts == 'learned':
            del fields['handoff_concepts']
        if not self.task_changes:
            del fields['task_changes']
        return dict(fields, concepts=list(self.concepts), seed=seed)


def copy_weights(source: str, dest: str) -> None:
    """The control concepts' `.npz` and `.json` of `source` into `dest`, each file atomically."""
    os.makedirs(dest, exist_ok=True)
    for name in learned.CONTROL_CONCEPTS:
        for suffix in ('.npz', '.json'):
            path = os.path.join(source, name + suffix)
            if os.path.exists(path):
                shipping.copy_atomically(path, os.path.join(dest, name + suffix))


def step_seed(seed: int, round_index: int, concept: str) -> int:
    """The TRPO seed of `concept`'s step in round `round_index` of a run seeded `seed`."""
    return seeding.derive(seed, 'stage', round_index, learned.CONTROL_CONCEPTS.index(concept))


class InNetworkTraining:
    """One run of going round the concepts, in `out_dir`."""

    def __init__(self, out_dir: str, config: InNetworkConfig = InNetworkConfig(), seed: int = 0):
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise ValueError(f'{out_dir} is a file, not a run folder')
        self.out_dir, self.config, self.seed = out_dir, config, seed
        self.weights = self.path('weights')
        settings = config.settings(seed)
        self.state = runs.read_json(self.path(STATE_FILE)) if os.path.exists(self.path(STATE_FILE)) else None
        if self.state is None:
            self.state = dict(settings=settings, start=None, steps=[])
        elif self.state['settings'] != settings:
            raise ValueError(f'{out_dir} holds a run with {self.state["settings"]}, not {settings}; use another '
                             'output folder')

    def path(self, *parts: str) -> str:
        return os.path.join(self.out_dir, *parts)

    def _save(self) -> None:
        runs.write_json_atomically(self.path(STATE_FILE), self.state)

    def _evaluate(self, weights_dir: str) -> dict:
        network = library.build('multilevel', 'learned', weights_dir=weights_dir)
        measured = evaluation.evaluate_network(network, self.config.network_episodes, self.config.network_seed)
        return dict(successes=measured.successes, failures_by_concept=measured.failures_by_concept,
                    failure_causes=measured.failure_causes, wall_seconds=round(measured.wall_seconds, 1))

    @property
    def successes(self) -> int:
        """The kept network's successes in the deciding evaluation."""
        kept = [s for s in self.state['steps'] if s['kept']]
        return (kept[-1] if kept else self.state['start'])['network']['successes']

    def run(self, progress_bar: bool = False) -> dict:
        """Runs every step not yet finished; returns the state (`in_network.json`)."""
        if self.state['start'] is None:
            copy_weights(self.config.start_weights, self.weights)
            self.state['start'] = dict(weights=self.config.start_weights, network=self._evaluate(self.weights),
                                       digests=learned.weights_digests(self.weights))
            self._save()
        for round_index in range(self.config.rounds):
            for concept in self.config.concepts:
                if not any(s['round'] == round_index and s['concept'] == concept for s in self.state['steps']):
                    self._step(round_index, concept, progress_bar)
            if not any(s['kept'] for s in self.state['steps'] if s['round'] == round_index):
                break  # Nothing this round did better: the network has stopped moving.
        return self.state

    def _step(self, round_index: int, concept: str, progress_bar: bool) -> None:
        name = f'round-{round_index}-{concept}'
        training = concept_training.ConceptTrainingConfig(
            concept, self.config.steps, task_overrides=dict(learned.trained_overrides(self.weights, concept),
                                                            **self.config.task_changes.get(concept, {})),
            workers=self.config.workers, eval_every=self.config.eval_every, eval_episodes=self.config.eval_episodes,
            init_from=os.path.join(self.weights, f'{concept}.npz'), network_handoffs=self.config.handoff_share,
            handoff_weights=self.weights, handoff_concepts=self.config.handoff_concepts,
            successor_bonus=self.config.successor_bonus if concept in successor_bonus.CONCEPTS_WITH_SUCCESSORS else 0.0)
        run_dir = self.path('runs', name)
        result = concept_training.train_concept(training, out_dir=run_dir, progress_bar=progress_bar,
                                                seed=step_seed(self.seed, round_index, concept))
        candidate = self.path('candidates', name)
        copy_weights(self.weights, candidate)
        shipping.ship_concept(run_dir, candidate, episodes=self.config.ship_episodes)
        network = self._evaluate(candidate)
        kept = network['successes'] > self.successes
        if kept:
            copy_weights(candidate, self.weights)
        self.state['steps'].append(dict(
            round=round_index, concept=concept, run=run_dir, network=network, kept=kept,
            training_env_steps=result.env_steps, training_final_success=result.final_success_rate,
            training_wall_seconds=round(
                runs.read_json(os.path.join(run_dir, runs.PROGRESS_FILE))['wall_seconds'])))
        self._save()
