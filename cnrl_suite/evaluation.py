"""Evaluating a concept network on randomized episodes, and a control concept in its own task.

Every launcher and every training run's periodic evaluation goes through these two functions, so a
success rate means the same thing wherever it is printed::

    network = library.build('multilevel', 'learned')
    result = evaluation.evaluate_network(network, episodes=100, seed=1)
    result.success_rate, result.failed_episodes
"""

import collections
import dataclasses
import time
from typing import Any, Dict, List, Optional

import numpy as np
from cnrl_suite import hierarchy
from cnrl_suite import kinematics
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import progress as progress_bars
import tasks
from tasks.shared import configs
from tasks.shared.concept import Outcome


@dataclasses.dataclass
class NetworkEvaluation:
    """What `evaluate_network` measured: episode outcomes, how each concept's activations ended, speed.

    `failures` counts failed episodes by the episode's outcome; `failure_causes` by the last control
    concept to fail and how (`'lift: prism_tipped'`), `failures_by_concept` by that concept alone.
    `failed_episodes` holds each failure's index in the run, its cause and every activation that ended
    in it, in order (`[concept, how, steps, what was measured]`), so that the episode can be replayed
    onto a timeline.
    `activation_outcomes` counts, per concept, how its activations ended.
    """
    seed: int
    episodes: int
    successes: int
    env_steps: int
    mean_return: float
    failures: Dict[str, int]
    failure_causes: Dict[str, int]
    failures_by_concept: Dict[str, int]
    failed_episodes: List[Dict[str, Any]]
    activations: Dict[str, int]
    activation_outcomes: Dict[str, Dict[str, int]]
    concept_steps: Dict[str, int]
    decisions: Dict[str, int]
    steps_per_second: float
    wall_seconds: float
    ik_solves_per_episode: float

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes

    def activation_success_rate(self, concept: str) -> float:
        """The share of `concept`'s ended activations that succeeded (0 if it never ended)."""
        outcomes = self.activation_outcomes.get(concept, {})
        return outcomes.get(Outcome.SUCCESS.value, 0) / max(sum(outcomes.values()), 1)

    def to_dict(self) -> Dict[str, Any]:
        """The JSON form, with `success_rate` beside the counts."""
        return dict(dataclasses.asdict(self), success_rate=self.success_rate)

    def report(self) -> str:
        """The summary `launch.evaluate` prints."""
        lines = [f'{self.successes}/{self.episodes} succeeded ({100 * self.success_rate:.1f}%), '
                 f'{self.env_steps} env steps, {self.steps_per_second:.0f} steps/s, '
                 f'{self.ik_solves_per_episode:.1f} IK solves per episode',
                 f'failures: {self.failures or "none"}']
        if self.failure_causes:
            lines.append(f'failure causes (the last control concept to fail): {self.failure_causes}')
            listed = ', '.join(f'{f["episode"]} ({f["cause"]})' for f in self.failed_episodes)
            lines.append(f'failed episodes (`launch.record` with these flags and `--episode K` records one): '
                         f'{listed}')
        lines.append(f'activations: {self.activations}')
        return '\n'.join(lines)


@dataclasses.dataclass
class ConceptEvaluation:
    """What `evaluate_concept` measured: the success rate, mean return and each outcome's count."""
    concept: str
    seed: int
    episodes: int
    success_rate: float
    mean_return: float
    outcomes: Dict[str, int]
    checkpoint: Optional[str] = None  # With `evaluate_concept_checkpoint`: the checkpoint evaluated,
    trained_steps: Optional[int] = None  # the samples it was trained on,
    overrides: Optional[dict] = None  # and the task config's changes it ran with.

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)


def policy_summary(network_name: str, concepts: str, checkpoints: Dict[str, Optional[str]]) -> dict:
    """Which policy each of the network's selectors ran (Grasp: multilevel only) and, unless the concepts
    are scripted, the digests of the control concepts' weights: what a result names to be repeatable.

    Args:
      network_name: 'flat' or 'multilevel'.
      concepts: the concept source.
      checkpoints: {selector name: its DQN checkpoint, or None for its rule}.
    """
    summary = {'root_policy': checkpoints.get(library.ROOT) or 'rule'}
    if network_name == 'multilevel':
        summary['grasp_policy'] = checkpoints.get(library.GRASP) or 'rule'
    if concepts != 'scripted':
        summary['concept_weights'] = learned.weights_digests()
    return summary


def failure_cause(terminations, selectors) -> str:
    """The last control concept that ended short of success in a failed episode, and how; if none
    failed on its own, the one that the episode's end cut short."""
    failed = [t for t in terminations if t.concept not in selectors and t.reason is not Outcome.SUCCESS]
    if not failed:
        return 'no control concept failed'
    last = ([t for t in failed if not t.episode_end] or failed)[-1]
    return f'{last.concept}: {last.how}'


def evaluate_network(network, episodes: int, seed: int, progress: bool = False,
                     description: str = 'evaluate') -> NetworkEvaluation:
    """Runs `episodes` episodes of `network` (a `ConceptNetwork`) on the full task seeded with `seed`.

    Each episode's start depends only on `seed` and the episode's index, so episode K of a run is the
    one `launch.record --seed S --episode K` puts on a timeline.
    """
    configs.check_count(episodes, 'episodes')
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    selectors = {s.name for s in network.selectors}
    failures, causes, by_concept = collections.Counter(), collections.Counter(), collections.Counter()
    activations, concept_steps = collections.Counter(), collections.Counter()
    outcomes = collections.defaultdict(collections.Counter)
    successes, returns, failed_episodes = 0, 0.0, []
    solver = kinematics.shared_kinematics()
    solves_before = solver.solves
    start = time.perf_counter()
    for index in progress_bars.bar(range(episodes), desc=description, disable=not progress):
        summary = loop.run_episode()
        terminations = loop.last_terminations  # run_episode is one advance: the whole episode's ends.
        successes += summary.success
        returns += summary.episode_return
        for termination in terminations:
            outcomes[termination.concept][termination.reason.value] += 1
        if not summary.success:
            cause = failure_cause(terminations, selectors)
            failures[summary.outcome.value] += 1
            causes[cause] += 1
            by_concept[cause.partition(':')[0]] += 1
            failed_episodes.append(dict(episode=index, outcome=summary.outcome.value,
                                        env_steps=summary.env_steps, cause=cause,
                                        ended=[[t.concept, t.how, t.steps, t.detail] for t in terminations]))
        activations.update(summary.activations)
        concept_steps.update(summary.concept_steps)
    seconds = time.perf_counter() - start
    return NetworkEvaluation(
        seed=seed, episodes=episodes, successes=successes, env_steps=loop.env_steps,
        mean_return=returns / episodes, failures=dict(failures), failure_causes=dict(causes.most_common()),
        failures_by_concept=dict(by_concept.most_common()), failed_episodes=failed_episodes,
        activations=dict(activations), activation_outcomes={c: dict(o) for c, o in outcomes.items()},
        concept_steps=dict(concept_steps), decisions=dict(loop.decisions),
        steps_per_second=loop.env_steps / seconds, wall_seconds=seconds,
        ik_solves_per_episode=(solver.solves - solves_before) / episodes)


def evaluate_concept(actor, concept: str, episodes: int, seed: int, overrides: Optional[dict] = None,
                     environment=None) -> ConceptEvaluation:
    """Runs `actor` (an `agents.core.Actor`, e.g. a deterministic TRPO actor) for `episodes` episodes
    of `concept`'s task, its config changed by `overrides`, seeded with `seed`; or of `environment`,
    already loaded so, where the actor reads more of it than its observations (the scripted ones)."""
    configs.check_count(episodes, 'episodes')
    if environment is None:
        environment = tasks.load(concept, seed=seed, **(overrides or {}))
    successes, returns, outcomes = 0, [], {}
    try:
        for _ in range(episodes):
            timestep = environment.reset()
            actor.observe_first(timestep)
            total = 0.0
            while not timestep.last():
                timestep = environment.step(actor.select_action(timestep.observation))
                total += timestep.reward
            outcome = environment.task.outcome
            outcomes[outcome.value] = outcomes.get(outcome.value, 0) + 1
            successes += outcome is Outcome.SUCCESS
            returns.append(total)
    finally:
        environment.close()
    return ConceptEvaluation(concept=concept, seed=seed, episodes=episodes,
                             success_rate=successes / episodes, mean_return=float(np.mean(returns)),
                             outcomes=outcomes)


def evaluate_concept_checkpoint(concept: str, checkpoint: str, episodes: int, seed: int,
                                overrides: Optional[dict] = None) -> ConceptEvaluation:
    """`evaluate_concept` for the deterministic policy of a TRPO checkpoint trained in `concept`'s task.

    Raises:
      agents.checkpointing.CheckpointError: `checkpoint` is missing, corrupt or for another task.
    """
    overrides = dict(overrides or {})
    agent = learned.load_trpo_agent(checkpoint, concept, overrides)
    try:
        result = evaluate_concept(agent.actor(deterministic=True), concept, episodes, seed, overrides)
    finally:
        agent.close()
    return dataclasses.replace(result, checkpoint=checkpoint, trained_steps=agent.num_steps,
                               overrides=overrides)
