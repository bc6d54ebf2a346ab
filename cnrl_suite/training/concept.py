"""Training a control concept (Orient, Lift or Stack) with TRPO in its own task.

    from cnrl_suite import training

    result = training.train_concept(training.ConceptTrainingConfig('lift', steps=1_000_000),
                                    out_dir='runs/lift-0', seed=0)
    result.env_steps_to_95

`concept='grasp_and_stack'` trains one monolithic TRPO policy on the full task instead: the baseline
a concept network is compared with. Rollouts run in `workers` local processes (one per core by default;
the paper used 16). Every `eval_every` updates the deterministic policy is evaluated on `eval_episodes`
episodes of a separately seeded environment and the run is checkpointed (`trpo.npz`, and `best.npz`
whenever the evaluation success rate improves: TRPO with clipped actions can drift after it has learned).
"""

import dataclasses
import functools
import math
import time
from typing import Any, Dict, List, Mapping, Optional

from agents import ray_runtime
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from cnrl_suite import evaluation
from cnrl_suite import handoff_starts
from cnrl_suite import learned
from cnrl_suite import progress as progress_bars
from cnrl_suite import seeding
from cnrl_suite import successor_bonus as successor_bonus_module
from cnrl_suite.training import runs
import tasks
from tasks.shared import configs
from tasks.shared import start_replay

# The network's control concepts, and the full task: the monolithic baseline.
TRAINABLE = learned.CONTROL_CONCEPTS + ('grasp_and_stack',)


@dataclasses.dataclass(frozen=True)
class ConceptTrainingConfig:
    """What a concept's training run is: the task, its budget, its evaluations and where it starts."""
    # One of `TRAINABLE`.
    concept: str
    # Environment steps to train for (rounded up to whole TRPO batches).
    steps: int
    # Fields of the task's config to change, e.g. {'alpha_h': 1.0}; empty is the task as configured.
    task_overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    # Rollout workers (None: one per core; 0 or 1 steps the environment in this process).
    workers: Optional[int] = None
    # Where the workers run: 'local' processes or 'ray' actors (same batches); and the Ray cluster to
    # join (None: a running local one, else a new one; 'auto'; 'HOST:PORT'). Not part of the settings:
    # a run may resume on the other backend.
    backend: str = 'local'
    ray_address: Optional[str] = None
    # Updates between evaluations, and episodes per evaluation.
    eval_every: int = 25
    eval_episodes: int = 20
    # Stop once an evaluation reaches this success rate (None: train the whole budget).
    target_success: Optional[float] = None
    # Fine-tune: start from this TRPO checkpoint's policy, value function and normalizer.
    init_from: Optional[str] = None
    # Share of training resets that replay a start whose episode failed (`tasks.shared.start_replay`).
    replay_failed_starts: float = 0.0
    # Share of resets, training and evaluation, that start where the two-level network starts this
    # concept, made afresh (`cnrl_suite.handoff_starts`); 0: the task's own starts.
    network_handoffs: float = 0.0
    # The learned concepts of that network (None: the shipped weights, `learned.WEIGHTS_DIR`).
    handoff_weights: Optional[str] = None
    # Where that network's Orient, Lift and Stack come from (`library.CONCEPT_SOURCES`): 'learned',
    # 'mixed' (learned where handoff_weights has them, scripted elsewhere) or 'scripted'.
    handoff_concepts: str = 'learned'
    # Reward added at a successful end of a training episode when that network, run on from there,
    # completes the full task within its step limit (`cnrl_suite.successor_bonus`); 0: none. Our
    # choice, after Adversarial Skill Chaining; it needs network_handoffs.
    successor_bonus: float = 0.0

    FIELD_BOUNDS = dict(
        concept=configs.one_of(*TRAINABLE), steps=configs.COUNT, workers=configs.at_least(0),
        eval_every=configs.COUNT, eval_episodes=configs.COUNT, target_success=configs.UNIT_INTERVAL,
        replay_failed_starts=configs.Bound(0.0, 1.0, high_open=True), network_handoffs=configs.UNIT_INTERVAL,
        successor_bonus=configs.NON_NEGATIVE)

    def __post_init__(self):
        configs.check_fields(self)
        ray_runtime.check_backend(self.backend)
        tasks.make_config(self.concept, **self.task_overrides)  # Raises for unknown or bad fields.
        try:
            self.handoffs()  # Checks the hand-offs' own fields: which concepts a network hands over.
        except ValueError as e:
            raise ValueError(f'network hand-offs start a concept of the network: {e}') from None
        for name, default in (('handoff_weights', None), ('handoff_concepts', 'learned')):
            if getattr(self, name) != default and not self.network_handoffs:
                raise ValueError(f'{name} names the network that hands the concept over: set '
                                 'network_handoffs as well')
        if self.successor_bonus:
            if not self.network_handoffs:
                raise ValueError('successor_bonus runs on the network that hands the concept over: set '
                                 'network_handoffs as well')
            successor_bonus_module.SuccessorBonus(self.handoffs(), self.successor_bonus)  # Checks it.

    def handoffs(self) -> Optional[handoff_starts.NetworkHandoffs]:
        """Where the network hands this concept over, or None for the task's own starts."""
        if not self.network_handoffs:
            return None
        return handoff_starts.NetworkHandoffs(self.concept, self.network_handoffs, self.handoff_weights,
                                              concepts=self.handoff_concepts)

    def environment_factory(self, training: bool = True):
        """`factory(seed=...)` for the task the run steps; with `training` False, without failed-start
        replay or the successor bonus (evaluations: they measure the task's own success)."""
        return functools.partial(training_environment, self.concept, dict(self.task_overrides),
                                 self.replay_failed_starts if training else 0.0, handoffs=self.handoffs(),
                                 successor_bonus=self.successor_bonus if training else 0.0)

    def base_trpo_config(self) -> trpo_config.TRPOConfig:
        """The TRPO config that the run's changes apply to: the paper's, or the checkpoint's it starts from."""
        if self.init_from:
            return trpo_agent.TRPO.checkpoint_config(self.init_from)
        return trpo_config.TRPOConfig()

    def settings(self, seed: int, trpo: trpo_config.TRPOConfig) -> dict:
        """What a resume must match. Options at their defaults are left out, so that runs from before
        they existed still resume."""
        settings = dict(concept=self.concept, seed=seed)
        if self.task_overrides:
            settings['overrides'] = dict(self.task_overrides)
        trpo_overrides = runs.changed_fields(trpo, self.base_trpo_config())
        if trpo_overrides:
            settings['trpo_overrides'] = trpo_overrides
        if self.init_from:
            settings['init_from'] = self.init_from
        if self.replay_failed_starts:
            settings['replay_failed_starts'] = self.replay_failed_starts
        if self.network_handoffs:
            settings['network_handoffs'] = self.network_handoffs
            settings['handoff_weights'] = self.handoff_weights
            if self.handoff_concepts != 'learned':
                settings['handoff_concepts'] = self.handoff_concepts
        if self.successor_bonus:
            settings['successor_bonus'] = self.successor_bonus
        return settings


@dataclasses.dataclass
class ConceptTrainingResult:
    """What a concept's training run reached; `to_dict()` is its `result.json`.

    `env_steps_to_95` and `updates_to_95` are the samples and updates at the first evaluation at 95%
    success or better (None if none reached it).
    """
    settings: Dict[str, Any]
    commands: List[str]
    env_steps: int
    updates: int
    env_steps_to_95: Optional[int]
    updates_to_95: Optional[int]
    final_success_rate: float
    best_success_rate: float
    agent_seconds: float
    environment_seconds: float
    learner_seconds: float
    actor_seconds: float
    agent_share_of_wall_time: float
    trpo_config: Dict[str, Any]
    evaluations: List[Dict[str, Any]]
    checkpoint: str

    def to_dict(self) -> Dict[str, Any]:
        return runs.result_json(self, left_out=('learner_seconds', 'actor_seconds'))


def training_environment(concept: str, overrides: Mapping[str, Any], replay_share: float = 0.0, seed=None,
                         handoffs: Optional[handoff_starts.NetworkHandoffs] = None, successor_bonus: float = 0.0):
    """The task a rollout worker steps: `concept`'s, replaying failed starts for `replay_share` of its
    resets when that is positive, starting where a network hands it over as `handoffs` says, and
    earning `successor_bonus` at a success from which that network goes on to succeed."""
    environment = tasks.load(concept, seed=seed, **overrides)
    if handoffs is not None:
        handoffs.apply(environment)
        if successor_bonus:
            successor_bonus_module.SuccessorBonus(handoffs, successor_bonus).apply(environment)
    if replay_share:
        environment.task.replay_failed_starts(start_replay.FailedStartReplay(replay_share))
    return environment


class _ConceptRun:
    """One concept training run's pieces: the TRPO agent and the run's folder."""

    def __init__(self, config: ConceptTrainingConfig, trpo: trpo_config.TRPOConfig, out_dir: str,
                 seed: int, command: str):
        self.config, self.seed = config, seed
        self.run = runs.ResumableRun(out_dir, config.settings(seed, trpo), 'trpo.npz')
        factory = config.environment_factory()
        self.progress = dict(settings=self.run.settings, updates=[], evaluations=[], wall_seconds=0.0,
                             best_success=-1.0)
        stored = self.run.load()
        if stored is not None:
            self.agent = trpo_agent.TRPO.from_checkpoint(self.run.checkpoint, factory, seed=seed,
                                                         num_workers=config.workers, workers=True,
                                                         backend=config.backend, ray_address=config.ray_address)
            self.progress = stored
            print(f'resuming from {self.run.checkpoint}: {self.agent.num_steps} steps, '
                  f'{self.agent.num_updates} updates')
        else:
            self.agent = trpo_agent.TRPO(factory, trpo, seed=seed, num_workers=config.workers,
                                         backend=config.backend, ray_address=config.ray_address)
            if config.init_from:
                try:
                    self.agent.load_weights(config.init_from)
                except BaseException:
                    self.agent.close()
                    raise
                print(f'fine-tuning from {config.init_from}')
        self.progress['eval_episodes'] = config.eval_episodes
        if config.network_handoffs:  # The frozen concepts its starts came from, as the run began.
            self.progress.setdefault('handoff_concept_weights',
                                     learned.weights_digests(config.handoff_weights or learned.WEIGHTS_DIR))
        self.progress.setdefault('commands', []).append(command)
        self.clock = time.perf_counter()  # Wall time up to here is in progress['wall_seconds'].

    def count_wall_time(self) -> None:
        now = time.perf_counter()
        self.progress['wall_seconds'] += now - self.clock
        self.clock = now

    def evaluate(self) -> float:
        """Evaluates the deterministic policy, checkpoints, and returns its success rate."""
        agent, config, progress = self.agent, self.config, self.progress
        seed = seeding.derive(self.seed, 'evaluation', agent.num_updates)
        result = evaluation.evaluate_concept(
            agent.actor(deterministic=True), config.concept, config.eval_episodes, seed,
            environment=config.environment_factory(training=False)(seed=seed))
        progress['evaluations'].append(dict(updates=agent.num_updates, env_steps=agent.num_steps,
                                            success_rate=result.success_rate,
                                            mean_return=result.mean_return, outcomes=str(result.outcomes)))
        best = result.success_rate > progress['best_success']
        if best:
            progress['best_success'] = result.success_rate
        self.count_wall_time()  # Saved with the checkpoint: timings add up over resumes.
        self.run.save(agent, progress, {'metrics.csv': progress['updates'],
                                        'evaluations.csv': progress['evaluations']},
                      also=('best.npz',) if best else ())
        return result.success_rate

    def train(self, progress_bar: bool) -> None:
        agent, config, progress = self.agent, self.config, self.progress
        bar = progress_bars.bar(total=config.steps, initial=min(agent.num_steps, config.steps), unit='step',
                                desc=f'TRPO {config.concept}', disable=not progress_bar)
        while agent.num_steps < config.steps:
            metrics = agent.update()
            bar.n = min(agent.num_steps, config.steps)
            bar.refresh()
            if metrics['restarted_workers']:
                progress.setdefault('worker_restarts', []).append(
                    dict(updates=agent.num_updates, workers=metrics['restarted_workers']))
                bar.write(f'update {agent.num_updates}: rollout worker(s) {metrics["restarted_workers"]} '
                          'died; replaced with new seeds, their segments collected again')
            progress['updates'].append(dict(
                updates=agent.num_updates, env_steps=agent.num_steps,
                mean_episode_return=metrics['mean_episode_return'], episodes=len(metrics['episode_returns']),
                mean_kl=float(metrics['mean_kl']), entropy=float(metrics['entropy']),
                value_loss=float(metrics['value_loss'])))
            if not math.isnan(metrics['mean_episode_return']):
                bar.set_postfix(ret=f'{metrics["mean_episode_return"]:.1f}')
            if agent.num_updates % config.eval_every == 0:
                rate = self.evaluate()
                bar.set_postfix(ret=f'{metrics["mean_episode_return"]:.1f}', success=f'{rate:.2f}')
                if config.target_success is not None and rate >= config.target_success:
                    break
        bar.close()
        if not progress['evaluations'] or progress['evaluations'][-1]['updates'] != agent.num_updates:
            self.evaluate()


def train_concept(config: ConceptTrainingConfig, trpo: Optional[trpo_config.TRPOConfig] = None,
                  out_dir: str = 'runs/concept', seed: int = 0, progress_bar: bool = False,
                  command: Optional[str] = None) -> ConceptTrainingResult:
    """Trains `config.concept` with TRPO into `out_dir`.

    Args:
      config: the task, budget, evaluations and start.
      trpo: TRPO's settings (default the paper's, or with `config.init_from` the checkpoint's).
      out_dir: the run's folder: `trpo.npz`, `best.npz`, `progress.json`, `metrics.csv` (one row per
        update), `evaluations.csv`, `learning_curve.png` and `result.json`. A run killed and started
        again with the same folder and settings resumes from its last checkpoint exactly: its
        workers replay their running episodes, and the run writes what it would have without the
        kill (on the same machine and versions; resume with the same `workers`).
      seed: seeds the agent, its workers' environments and the evaluations.
      progress_bar: show a tqdm bar.
      command: how the run was started, kept in its `commands` (default: this call, in words).

    Raises:
      ValueError: `out_dir` holds a run with other settings.
      agents.checkpointing.CheckpointError: `config.init_from` is not a usable TRPO checkpoint.
    """
    trpo = trpo if trpo is not None else config.base_trpo_config()
    run = _ConceptRun(config, trpo, out_dir, seed, command or f'train_concept({config!r}, seed={seed})')
    try:
        run.train(progress_bar)
    finally:
        run.count_wall_time()
        run.agent.close()
    runs.write_json_atomically(run.run.progress_path, run.progress)
    timing = run.agent.timing  # Over every segment of a resumed run, as the wall time.
    wall = max(run.progress['wall_seconds'], 1e-9)
    agent_seconds = timing['learner_seconds'] + timing['actor_seconds']
    evaluations = run.progress['evaluations']
    first = runs.first_evaluation_reaching(evaluations, runs.SUCCESS_TARGET)
    result = ConceptTrainingResult(
        settings=run.run.settings, commands=run.progress['commands'], env_steps=run.agent.num_steps,
        updates=run.agent.num_updates, env_steps_to_95=first and first['env_steps'],
        updates_to_95=first and first['updates'], final_success_rate=evaluations[-1]['success_rate'],
        best_success_rate=run.progress['best_success'], agent_seconds=agent_seconds,
        environment_seconds=timing['environment_seconds'], learner_seconds=timing['learner_seconds'],
        actor_seconds=timing['actor_seconds'], agent_share_of_wall_time=agent_seconds / wall,
        trpo_config=dataclasses.asdict(trpo), evaluations=evaluations, checkpoint=run.run.checkpoint)
    runs.write_json_atomically(run.run.path(runs.RESULT_FILE), result.to_dict())
    updates = run.progress['updates']
    runs.plot_curve(run.run.path(runs.CURVE_FILE), [u['env_steps'] for u in updates],
                    {'mean training episode return': [u['mean_episode_return'] for u in updates]},
                    'environment steps', f'TRPO {config.concept}, seed {seed}')
    return result
