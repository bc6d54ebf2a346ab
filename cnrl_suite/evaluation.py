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

from agents import checkpointing
from agents import ray_runtime
from agents.trpo import workers as workers_lib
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


def policy_summary(network_name: str, concepts: str, checkpoints: Dict[str, Optional[str]],
                   recovery: bool = False) -> dict:
    """Which policy each of the network's selectors ran (Grasp: multilevel only) and, unless the concepts
    are scripted, the digests of the control concepts' weights: what a result names to be repeatable.

    Args:
      network_name: 'flat' or 'multilevel'.
      concepts: the concept source.
      checkpoints: {selector name: its DQN checkpoint, or None for its rule}.
      recovery: whether the root has Release and Restack (`library.multilevel(recovery=True)`).
    """
    summary = {'root_policy': checkpoints.get(library.ROOT) or 'rule', 'recovery': recovery}
    if network_name == 'multilevel':
        summary['grasp_policy'] = checkpoints.get(library.GRASP) or 'rule'
    if concepts != 'scripted':
        summary['concept_weights'] = learned.weights_digests()
    return summary


def failure_cause(terminations, selectors) -> str:
    """The last control concept that ended short of success in a failed episode, and how; if none
    failed on its own, the one that the episode's end cut short. A recovery concept (Release, Restack)
    is blamed only when nothing else failed, and then the first to fail: one that fails after another
    concept lost the prism did not lose it."""
    failed = [t for t in terminations if t.concept not in selectors and t.reason is not Outcome.SUCCESS]
    if not failed:
        return 'no control concept failed'
    own = [t for t in failed if t.concept not in library.RECOVERY_CONCEPTS]
    if own:
        blamed = ([t for t in own if not t.episode_end] or own)[-1]
    else:
        blamed = ([t for t in failed if not t.episode_end] or failed)[0]
    return f'{blamed.concept}: {blamed.how}'


@dataclasses.dataclass
class EpisodeRecord:
    """What one evaluation episode contributes to a `NetworkEvaluation`; shards return these."""
    index: int
    success: bool
    outcome: str
    episode_return: float
    env_steps: int
    ended: List[list]  # [concept, outcome, how, steps, detail], every activation that ended, in order.
    cause: Optional[str]  # The failure's cause (None if it succeeded).
    activations: Dict[str, int]
    concept_steps: Dict[str, int]
    decisions: Dict[str, int]
    ik_solves: int


def run_episodes(network, seed: int, first: int, count: int, progress: bool = False,
                 description: str = 'evaluate') -> List[EpisodeRecord]:
    """Episodes `first` to `first + count - 1` of an evaluation of `network` at `seed`: the shard
    of one worker."""
    environment = tasks.load('grasp_and_stack', seed=seed)
    hierarchy.skip_starts(environment, first)
    loop = hierarchy.HierarchicalLoop(network, environment, keep_trace=False)
    selectors = {s.name for s in network.selectors}
    solver = kinematics.shared_kinematics()
    records = []
    try:
        for index in progress_bars.bar(range(first, first + count), desc=description, disable=not progress):
            solves = solver.solves
            summary = loop.run_episode()
            terminations = loop.last_terminations  # run_episode is one advance: the whole episode's ends.
            records.append(EpisodeRecord(
                index=index, success=summary.success, outcome=summary.outcome.value,
                episode_return=summary.episode_return, env_steps=summary.env_steps,
                ended=[[t.concept, t.reason.value, t.how, t.steps, t.detail] for t in terminations],
                cause=None if summary.success else failure_cause(terminations, selectors),
                activations=summary.activations, concept_steps=summary.concept_steps,
                decisions=summary.decisions, ik_solves=solver.solves - solves))
    finally:
        environment.close()
    return records


def summarize(records: List[EpisodeRecord], seed: int, wall_seconds: float) -> NetworkEvaluation:
    """The `NetworkEvaluation` of episode records, in episode order (whichever worker ran them)."""
    records = sorted(records, key=lambda r: r.index)
    if [r.index for r in records] != list(range(len(records))):
        raise ValueError('the records are not episodes 0, 1, ... of one evaluation')
    failures, causes, by_concept = collections.Counter(), collections.Counter(), collections.Counter()
    activations, concept_steps, decisions = collections.Counter(), collections.Counter(), collections.Counter()
    outcomes = collections.defaultdict(collections.Counter)
    successes, returns, failed_episodes = 0, 0.0, []
    for record in records:
        successes += record.success
        returns += record.episode_return
        for concept, outcome, _, _, _ in record.ended:
            outcomes[concept][outcome] += 1
        if not record.success:
            failures[record.outcome] += 1
            causes[record.cause] += 1
            by_concept[record.cause.partition(':')[0]] += 1
            failed_episodes.append(dict(episode=record.index, outcome=record.outcome,
                                        env_steps=record.env_steps, cause=record.cause,
                                        ended=[[c, how, steps, detail] for c, _, how, steps, detail in record.ended]))
        activations.update(record.activations)
        concept_steps.update(record.concept_steps)
        decisions.update(record.decisions)
    episodes = len(records)
    env_steps = sum(r.env_steps for r in records)
    return NetworkEvaluation(
        seed=seed, episodes=episodes, successes=successes, env_steps=env_steps,
        mean_return=returns / episodes, failures=dict(failures), failure_causes=dict(causes.most_common()),
        failures_by_concept=dict(by_concept.most_common()), failed_episodes=failed_episodes,
        activations=dict(activations), activation_outcomes={c: dict(o) for c, o in outcomes.items()},
        concept_steps=dict(concept_steps), decisions=dict(decisions),
        steps_per_second=env_steps / wall_seconds, wall_seconds=wall_seconds,
        ik_solves_per_episode=sum(r.ik_solves for r in records) / episodes)


def shards(episodes: int, workers: int) -> List[tuple]:
    """(first episode, count) of each worker's contiguous share, the first workers taking the remainder."""
    counts = workers_lib.split_steps(episodes, min(workers, episodes))
    firsts = np.cumsum([0] + counts[:-1]).tolist()
    return list(zip(firsts, counts))


def evaluate_network(network, episodes: int, seed: int, progress: bool = False,
                     description: str = 'evaluate', workers: int = 0, backend: str = 'local',
                     ray_address: Optional[str] = None) -> NetworkEvaluation:
    """Runs `episodes` episodes of `network` (a `ConceptNetwork`) on the full task seeded with `seed`.

    Each episode's start depends only on `seed` and the episode's index, so episode K of a run is the
    one `launch.record --seed S --episode K` puts on a timeline, and the result (successes, failures,
    failed episodes, every count) is the same whichever way the episodes are split.

    Args:
      workers: with the 'ray' backend, how many Ray tasks share the episodes (contiguous shards);
        the 'local' backend runs them all here.
      backend: 'local' or 'ray'.
      ray_address: the Ray cluster to join (`agents.ray_runtime.connect`).
    """
    configs.check_count(episodes, 'episodes')
    ray_runtime.check_backend(backend)
    start = time.perf_counter()
    if backend == 'local':
        records = run_episodes(network, seed, 0, episodes, progress, description)
    else:
        configs.check_count(workers, 'workers')
        records = _run_on_ray(network, seed, shards(episodes, workers), ray_address, progress, description)
    return summarize(records, seed, time.perf_counter() - start)


def _run_on_ray(network, seed, parts, ray_address, progress, description) -> List[EpisodeRecord]:
    """Each shard of `parts` as a Ray task of one CPU; the network is sent once."""
    ray = ray_runtime.connect(ray_address)
    remote = ray.remote(num_cpus=1)(run_episodes)
    shared = ray.put(network)
    pending = {remote.remote(shared, seed, first, count): count for first, count in parts}
    records = []
    bar = progress_bars.bar(total=sum(pending.values()), desc=description, disable=not progress)
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        records.extend(ray.get(done[0]))
        bar.update(pending.pop(done[0]))
    bar.close()
    return records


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
    actor = learned.load_trpo_actor(checkpoint, concept, overrides)
    result = evaluate_concept(actor, concept, episodes, seed, overrides)
    return dataclasses.replace(result, checkpoint=checkpoint,
                               trained_steps=int(checkpointing.extra(checkpoint)['num_steps']), overrides=overrides)
