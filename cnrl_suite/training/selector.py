"""Training a concept network's selector with DQN over frozen children, through the hierarchical loop.

    from agents.dqn import config as dqn_config
    from cnrl_suite import training

    result = training.train_selector(
        training.SelectorTrainingConfig(network='multilevel', concepts='learned', max_env_steps=22_000),
        dqn_config.DQNConfig(), out_dir='runs/root', seed=0)
    result.env_steps_to_95

As in the paper, every `eval_every` (50) training episodes the greedy policy is evaluated on
`eval_episodes` (10) episodes. Training episodes run through `agents.EnvironmentLoop` over
`hierarchy.SelectorEnvironment`, the selector's SMDP. The other selectors keep their fixed rules, or the
frozen checkpoint given (Grasp's, for the root), and act as deployed ones do, masking children outside
their regions; only the trained one may pick those (the paper's no-op variant, `invalid_child='noop'`).
"""

import dataclasses
import os
import time
from typing import Any, Dict, List, Optional

from agents import environment_loop
from agents.dqn import agent as dqn_agent
from agents.dqn import config as dqn_config
from cnrl_suite import evaluation
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import progress as progress_bars
from cnrl_suite import library
from cnrl_suite import seeding
from cnrl_suite.training import runs
import tasks
from tasks.shared import configs

EVAL_EVERY_EPISODES = 50  # Paper: ten test episodes for every 50 training episodes.
EVAL_EPISODES = 10
# Choice: a choice outside the child's region costs 10% of the selector's best step reward. With the
# paper's 0 the wasted step costs only 1 - gamma of the choice's value (docs/experiments.md).
INVALID_CHOICE_PENALTY = 0.1
_MODES = ('mask', 'noop')


@dataclasses.dataclass(frozen=True)
class SelectorTrainingConfig:
    """What a selector's training run is: the network, the selector, its budget and its evaluations."""
    # 'flat' or 'multilevel' (`library.NETWORKS`).
    network: str = 'multilevel'
    # The control concepts: 'scripted', 'learned' (the shipped weights) or 'mixed'.
    concepts: str = 'scripted'
    # The selector trained: the root (`library.ROOT`) or, in the multilevel network, `library.GRASP`.
    selector: str = library.ROOT
    # Training transitions (environment steps of training episodes; the paper's budget is 22,000).
    max_env_steps: int = runs.SELECTOR_BUDGET
    # In training, children outside their validity region: chosen and answered with one no-op step
    # ('noop', the paper's variant) or masked out of the choice ('mask').
    invalid_child: str = 'noop'
    # 'noop': what such a choice costs, as a share of the selector's best step reward (paper: 0).
    invalid_choice_penalty: float = INVALID_CHOICE_PENALTY
    # How evaluation episodes treat such children: 'noop', judging the choices learned (with masks
    # most choices are forced), or 'mask', as a deployed network runs.
    eval_invalid_child: str = 'noop'
    # Validity regions: 'deployment' or 'training' (`library.REGIONS`).
    regions: str = 'deployment'
    # Training episodes between evaluations, and episodes per evaluation (paper: 50 and 10).
    eval_every: int = EVAL_EVERY_EPISODES
    eval_episodes: int = EVAL_EPISODES
    # Stop at the first evaluation that reaches 95% (`runs.SUCCESS_TARGET`).
    stop_at_target: bool = False
    # Multilevel, training the root: a trained Grasp selector's checkpoint, frozen (the paper trained
    # each selector after its children); None leaves Grasp its rule.
    grasp_checkpoint: Optional[str] = None
    # Where the learned concepts' weights are (None: the shipped ones, `learned.WEIGHTS_DIR`).
    weights_dir: Optional[str] = None
    # Release and Restack as the root's last children (`library.build(..., recovery=True)`): a root
    # trained so has two more actions. Our addition, not the paper's.
    recovery: bool = False

    FIELD_BOUNDS = dict(
        network=configs.one_of(*library.NETWORKS), concepts=configs.one_of(*library.CONCEPT_SOURCES),
        max_env_steps=configs.COUNT, invalid_child=configs.one_of(*_MODES),
        invalid_choice_penalty=configs.NON_NEGATIVE, eval_invalid_child=configs.one_of(*_MODES),
        regions=configs.one_of(*library.REGIONS), eval_every=configs.COUNT, eval_episodes=configs.COUNT)

    def __post_init__(self):
        configs.check_fields(self)
        library.policy_keyword(self.network, self.selector)  # Raises for a selector the network lacks.
        if self.grasp_checkpoint and self.selector == library.GRASP:
            raise ValueError('`grasp_checkpoint` gives a trained Grasp to the root; it cannot also be '
                             'the selector being trained')

    def settings(self, seed: int, dqn: dqn_config.DQNConfig) -> dict:
        """What a resume must match. Options at their defaults are left out, so that runs from before
        they existed still resume."""
        settings = dict(network=self.network, concepts=self.concepts, invalid_child=self.invalid_child,
                        invalid_choice_penalty=self.invalid_choice_penalty,
                        eval_invalid_child=self.eval_invalid_child, regions=self.regions, seed=seed)
        if self.selector != library.ROOT:
            settings['selector'] = self.selector
        if self.grasp_checkpoint:
            settings['grasp_checkpoint'] = os.path.abspath(self.grasp_checkpoint)
        if self.weights_dir:
            settings['weights_dir'] = os.path.abspath(self.weights_dir)
        if self.recovery:
            settings['recovery'] = True
        dqn_overrides = runs.changed_fields(dqn, dqn_config.DQNConfig())
        if dqn_overrides:
            settings['dqn_overrides'] = dqn_overrides
        for name, default in (('eval_every', EVAL_EVERY_EPISODES), ('eval_episodes', EVAL_EPISODES)):
            if getattr(self, name) != default:  # The first evaluation at 95% depends on them.
                settings[name] = getattr(self, name)
        return settings


@dataclasses.dataclass
class SelectorTrainingResult:
    """What a selector's training run reached; `to_dict()` is its `result.json`.

    `env_steps_to_95` and `decisions_to_95` are the training transitions and the selector's decisions
    at the first evaluation at 95% success or better (None if none reached it).
    """
    settings: Dict[str, Any]
    selector: str
    eval_every: int
    eval_episodes: int
    env_steps_to_95: Optional[int]
    decisions_to_95: Optional[int]
    env_steps: int
    decisions: int
    episodes: int
    eval_env_steps: int
    final_success_rate: float
    final_task_success_rate: Optional[float]
    agent_share_of_wall_time: float
    wall_seconds: float
    time_split: Dict[str, float]  # Shares of the wall time (`_SelectorRun.time_split`).
    dqn_config: Dict[str, Any]
    evaluations: List[Dict[str, Any]]
    checkpoint: str

    def to_dict(self) -> Dict[str, Any]:
        return runs.result_json(self)


# Where a selector run's time goes, as `time_split` names it: the progress key of its seconds.
_TIME_SPLIT = {'environment': 'environment_seconds', 'concepts': 'concept_seconds', 'dqn': 'agent_seconds'}


def frozen_policies(config: SelectorTrainingConfig) -> dict:
    """The `library.build` policies of the selectors not trained: Grasp's checkpoint, if given."""
    return learned.dqn_selector_policies({library.GRASP: config.grasp_checkpoint}, config.network,
                                         config.concepts, 'mask', config.weights_dir, recovery=config.recovery)


def training_environment(config: SelectorTrainingConfig, seed: int,
                         frozen: Optional[dict] = None) -> hierarchy.SelectorEnvironment:
    """The selector's SMDP as its training run steps it: the network with the other selectors frozen
    (`frozen`, default `frozen_policies(config)`), on the full task seeded from `seed`."""
    frozen = frozen_policies(config) if frozen is None else frozen
    network = library.build(config.network, config.concepts, invalid_child={config.selector: config.invalid_child},
                            regions=config.regions, weights_dir=config.weights_dir, recovery=config.recovery,
                            **frozen)
    environment = tasks.load('grasp_and_stack', seed=seeding.derive(seed, 'environment'))
    loop = hierarchy.HierarchicalLoop(network, environment, keep_trace=False,
                                      invalid_choice_penalty=config.invalid_choice_penalty)
    return hierarchy.SelectorEnvironment(loop, config.selector)


class _SelectorRun:
    """One selector training run's pieces: the network, its loop, the agent and the run's folder."""

    def __init__(self, config: SelectorTrainingConfig, dqn: dqn_config.DQNConfig, out_dir: str, seed: int):
        self.config, self.seed = config, seed
        self.frozen = frozen_policies(config)
        self.run = runs.ResumableRun(out_dir, config.settings(seed, dqn), 'dqn.npz')
        self.environment = training_environment(config, seed, self.frozen)
        self.loop = self.environment.loop
        self.agent = dqn_agent.DQN(self.environment, dqn, seed=seeding.derive(seed, 'agent'))
        self.policy = learned.DQNSelectorPolicy(self.agent)
        self._evaluation_network = None  # The greedy policy's network, built at the first evaluation.
        self.progress = dict(settings=self.run.settings, episodes=0, env_steps=0, decisions=0,
                             eval_env_steps=0, evaluations=[], agent_seconds=0.0, wall_seconds=0.0)

    def resume(self) -> None:
        stored = self.run.load()
        if stored is None:
            return
        self.agent.restore(self.run.checkpoint)
        self.progress = stored
        if 'environment' in stored:  # Where the next training episode starts: the run goes on exactly.
            self.loop.environment.set_episode_start_state(runs.arrays_from_json(stored['environment']))
        self.loop.env_steps = stored['env_steps']
        self.loop.decisions[self.config.selector] = stored['decisions']
        print(f'resuming from {self.run.checkpoint}: {stored["episodes"]} episodes, '
              f'{stored["env_steps"]} transitions')

    def evaluate(self) -> float:
        """Evaluates the greedy policy, checkpoints, and returns the selector's success rate."""
        config, progress = self.config, self.progress
        self.policy.refresh()
        start = time.perf_counter()
        if self._evaluation_network is None:  # Built once: its policies are these objects, refreshed.
            policies = dict(self.frozen, **{library.policy_keyword(config.network, config.selector): self.policy})
            self._evaluation_network = library.build(
                config.network, config.concepts, invalid_child=config.eval_invalid_child, regions=config.regions,
                weights_dir=config.weights_dir, recovery=config.recovery, **policies)
        result = evaluation.evaluate_network(self._evaluation_network, config.eval_episodes,
                                             seeding.derive(self.seed, 'evaluation', progress['episodes']))
        rate = result.activation_success_rate(config.selector)
        progress['eval_env_steps'] += result.env_steps
        progress['evaluations'].append(dict(
            episodes=progress['episodes'], env_steps=progress['env_steps'], decisions=progress['decisions'],
            success_rate=rate, task_success_rate=result.success_rate, mean_return=result.mean_return,
            epsilon=self.agent.epsilon(), eval_seconds=time.perf_counter() - start))
        progress['environment'] = runs.arrays_to_json(self.loop.environment.episode_start_state())
        self._count_interval()  # The training since the last checkpoint and this evaluation, saved with it.
        self.run.save(self.agent, progress, {'metrics.csv': progress['evaluations']})
        return rate

    def train(self, progress_bar: bool) -> None:
        """Training episodes until the budget (or the target, with `stop_at_target`), evaluating on
        the cadence and once more at the end."""
        config, progress, agent = self.config, self.progress, self.agent
        loop = environment_loop.EnvironmentLoop(self.environment, agent)
        bar = progress_bars.bar(total=config.max_env_steps,
                                initial=min(progress['env_steps'], config.max_env_steps), unit='step',
                                desc=f'{config.network} {config.selector} selector', disable=not progress_bar)
        self._start_interval()
        reached = any(e['success_rate'] >= runs.SUCCESS_TARGET for e in progress['evaluations'])
        while progress['env_steps'] < config.max_env_steps and not (config.stop_at_target and reached):
            loop.run_episode()
            progress['episodes'] += 1
            bar.update(self.loop.env_steps - progress['env_steps'])
            progress['env_steps'] = self.loop.env_steps
            progress['decisions'] = self.loop.decisions[config.selector]
            if progress['episodes'] % config.eval_every == 0:
                rate = self.evaluate()
                reached = reached or rate >= runs.SUCCESS_TARGET
                bar.set_postfix(success=f'{rate:.2f}', eps=f'{agent.epsilon():.2f}')
        bar.close()
        if not progress['evaluations'] or progress['evaluations'][-1]['episodes'] != progress['episodes']:
            self.evaluate()
        else:
            self._count_interval()

    def _clocks(self) -> dict:
        """Seconds so far, by where they went: `_TIME_SPLIT`'s keys and the wall."""
        return dict(wall_seconds=time.perf_counter(), agent_seconds=sum(self.agent.timing.values()),
                    **self.loop.timing)

    def _start_interval(self) -> None:
        self._interval_start = self._clocks()

    def _count_interval(self) -> None:
        """Adds the time since the interval began to the progress, and begins the next."""
        now = self._clocks()
        for key, value in now.items():
            self.progress[key] = self.progress.get(key, 0.0) + value - self._interval_start[key]
        self._interval_start = now

    def time_split(self) -> Dict[str, float]:
        """The run's wall time by where it went, as shares: the environment's steps and resets, the
        control concepts' policies, DQN (acting, observing, learning), the evaluations, and the rest:
        the hierarchical loop's own Python and the selectors' environment around it."""
        progress = self.progress
        wall = max(progress['wall_seconds'], 1e-9)
        split = {name: progress.get(key, 0.0) / wall for name, key in _TIME_SPLIT.items()}
        split['evaluation'] = sum(e.get('eval_seconds', 0.0) for e in progress['evaluations']) / wall
        split['loop'] = 1.0 - sum(split.values())
        return split

    def result(self, dqn: dqn_config.DQNConfig) -> SelectorTrainingResult:
        progress, config = self.progress, self.config
        evaluations = progress['evaluations']
        first = runs.first_evaluation_reaching(evaluations, runs.SUCCESS_TARGET,
                                               keys=('env_steps', 'decisions'))
        return SelectorTrainingResult(
            settings=self.run.settings, selector=config.selector, eval_every=config.eval_every,
            eval_episodes=config.eval_episodes, env_steps_to_95=first and first['env_steps'],
            decisions_to_95=first and first['decisions'], env_steps=progress['env_steps'],
            decisions=progress['decisions'], episodes=progress['episodes'],
            eval_env_steps=progress['eval_env_steps'], final_success_rate=evaluations[-1]['success_rate'],
            final_task_success_rate=evaluations[-1].get('task_success_rate'),
            agent_share_of_wall_time=progress['agent_seconds'] / max(progress['wall_seconds'], 1e-9),
            wall_seconds=progress['wall_seconds'], time_split=self.time_split(), dqn_config=dataclasses.asdict(dqn),
            evaluations=evaluations, checkpoint=self.run.checkpoint)


def _curves(evaluations, selector) -> dict:
    curves = {f'{selector} success rate (evaluation)': [e['success_rate'] for e in evaluations]}
    if selector != library.ROOT:
        curves['task success rate (evaluation)'] = [e.get('task_success_rate') for e in evaluations]
    return curves


def train_selector(config: SelectorTrainingConfig, dqn: Optional[dqn_config.DQNConfig] = None,
                   out_dir: str = 'runs/selector', seed: int = 0, result_path: Optional[str] = None,
                   progress_bar: bool = False) -> SelectorTrainingResult:
    """Trains `config.selector` with DQN (`dqn`, the paper's settings by default) into `out_dir`.

    Writes `dqn.npz` (the checkpoint), `progress.json`, `metrics.csv`, `learning_curve.png` and the
    result's JSON (`result_path`, default `out_dir/result.json`). A run killed and started again with
    the same `out_dir` and settings resumes from its last evaluation exactly: the training
    environment's next start is saved with the agent, so the run writes what it would have without the
    kill (on the same machine and versions; timings aside).

    Raises:
      ValueError: `out_dir` holds a run with other settings.
      agents.checkpointing.CheckpointError: `config.grasp_checkpoint` is not a Grasp DQN checkpoint.
    """
    dqn = dqn if dqn is not None else dqn_config.DQNConfig()
    run = _SelectorRun(config, dqn, out_dir, seed)
    run.resume()
    run.train(progress_bar)
    result = run.result(dqn)
    runs.write_json_atomically(result_path or run.run.path(runs.RESULT_FILE), result.to_dict())
    runs.plot_curve(run.run.path(runs.CURVE_FILE), [e['env_steps'] for e in result.evaluations],
                    _curves(result.evaluations, config.selector), 'training transitions',
                    f'{config.network} {config.selector} selector (DQN), seed {seed}')
    return result
