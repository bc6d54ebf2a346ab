"""Other libraries' agents on our tasks: Stable-Baselines3 and sb3-contrib through `cnrl_suite.gym_envs`.

    from cnrl_suite import sb3_baselines

    config = sb3_baselines.BaselineConfig('ppo', 'orient', steps=1_000_000)
    result = sb3_baselines.train_baseline(config, out_dir='runs/ppo-orient-0', seed=0)
    result['env_steps_to_95']

PPO, SAC and TRPO learn a control concept in its own task (its flattened float32 observation, the
task's reward and ends); DQN and MaskablePPO learn a selector of the two-level network over the shipped
concepts, in its SMDP (`gym_envs.SelectorEnv`: DQN with the paper's no-op variant, as our DQN trains,
MaskablePPO with masks). Each agent keeps its library's default hyperparameters, on the CPU.

Before training and every `eval_every` environment steps the deterministic policy is evaluated as ours
are (`evaluation.evaluate_concept` in the task, or `evaluation.evaluate_network` with the policy as the
selector's) and the run is checkpointed: the model, the replay buffer of the off-policy agents and the
run's progress in one atomic file (`checkpoint.npz`), then `model.zip` for the library's own `load`. A
selector is evaluated in the variant it trained in: DQN in the no-op variant, as `train_selector`
evaluates ours, MaskablePPO with masks, where most choices are forced; the evaluation before training
says what an untrained policy scores there. A run started again with the same folder and settings
resumes from there; unlike ours, not bit for bit (the library does not save its environments' and
samplers' state). The budget counts environment steps for the selectors too, as ours does: a decision
takes as many steps as its child ran.
"""

import dataclasses
import io
import os
import time
from typing import Any, Dict, Optional

import numpy as np

from agents import checkpointing
from cnrl_suite import evaluation
from cnrl_suite import gym_envs
from cnrl_suite import library
from cnrl_suite import progress as progress_bars
from cnrl_suite import seeding
from cnrl_suite.training import runs
from tasks.shared import configs

CONTROL_AGENTS = ('ppo', 'sac', 'trpo')
SELECTOR_AGENTS = ('dqn', 'maskable_ppo')
CONTROL_TASKS = ('orient', 'lift', 'stack')
CHECKPOINT_FILE = 'checkpoint.npz'
MODEL_FILE = 'model.zip'  # The latest model alone, for `stable_baselines3.<Agent>.load`.


def _agent_class(agent: str):
    """The library's class for `agent` (imported here: the extra may be missing)."""
    try:
        import stable_baselines3  # pylint: disable=import-outside-toplevel
        import sb3_contrib  # pylint: disable=import-outside-toplevel
    except ImportError as e:
        raise ImportError("baselines need Stable-Baselines3: pip install -e '.[baselines]'") from e
    return dict(ppo=stable_baselines3.PPO, sac=stable_baselines3.SAC, dqn=stable_baselines3.DQN,
                trpo=sb3_contrib.TRPO, maskable_ppo=sb3_contrib.MaskablePPO)[agent]


@dataclasses.dataclass(frozen=True)
class BaselineConfig:
    """What a baseline run is: the agent, what it learns, its budget and its evaluations."""
    # One of CONTROL_AGENTS (with a task) or SELECTOR_AGENTS (with a selector).
    agent: str
    # A control concept's task (CONTROL_TASKS), or the two-level network's selector ('grasp_and_stack', 'grasp').
    target: str
    # Environment steps to train for.
    steps: int
    # Environment steps between evaluations, and episodes per evaluation (ours: 25 updates of 1,024, 20).
    eval_every: int = 25_600
    eval_episodes: int = 20
    # A selector's evaluation variant: 'noop' or 'mask'; None for the one it trains in (DQN 'noop',
    # MaskablePPO 'mask'). Control agents have none.
    eval_invalid_child: Optional[str] = None

    FIELD_BOUNDS = dict(steps=configs.COUNT, eval_every=configs.COUNT, eval_episodes=configs.COUNT)

    def __post_init__(self):
        configs.check_fields(self)
        if self.agent in CONTROL_AGENTS:
            if self.target not in CONTROL_TASKS:
                raise ValueError(f'{self.agent} learns a control concept, one of {CONTROL_TASKS}; got {self.target!r}')
        elif self.agent in SELECTOR_AGENTS:
            if self.target not in (library.ROOT, library.GRASP):
                raise ValueError(f'{self.agent} learns a selector of the two-level network ({library.ROOT!r} or '
                                 f'{library.GRASP!r}), not {self.target!r}')
        else:
            raise ValueError(f'`agent` must be one of {CONTROL_AGENTS + SELECTOR_AGENTS}, got {self.agent!r}')
        if self.eval_invalid_child is not None:
            if not self.is_selector:
                raise ValueError(f'`eval_invalid_child` is a selector\'s evaluation variant; {self.agent} learns a '
                                 'control concept')
            if self.eval_invalid_child not in ('noop', 'mask'):
                raise ValueError(f'`eval_invalid_child` must be "noop" or "mask", got {self.eval_invalid_child!r}')

    @property
    def is_selector(self) -> bool:
        return self.agent in SELECTOR_AGENTS

    @property
    def training_variant(self) -> str:
        """How the selector's environment treats a child outside its region: MaskablePPO masks it,
        DQN may choose it and gets a no-op step (the paper's variant)."""
        return 'mask' if self.agent == 'maskable_ppo' else 'noop'

    @property
    def evaluation_variant(self) -> str:
        return self.eval_invalid_child or self.training_variant


def make_environment(config: BaselineConfig, seed: int):
    """The Gymnasium environment the agent trains in, seeded from the run's seed."""
    if config.is_selector:
        environment = gym_envs.SelectorEnv('multilevel', 'learned', config.target,
                                           invalid_child=config.training_variant)
    else:
        environment = gym_envs.make_task(config.target, flatten=True)
    environment.reset(seed=seeding.derive(seed, 'environment'))
    return environment


class ConceptActor:
    """An SB3 model's deterministic action on a task's dm_env observation (an `agents.core.Actor`)."""

    def __init__(self, model, observation_space):
        self._model, self._space = model, observation_space

    def observe_first(self, timestep):
        del timestep  # Unused.

    def select_action(self, observation):
        from gymnasium import spaces  # pylint: disable=import-outside-toplevel
        flat = spaces.flatten(self._space, dict(observation)).astype(np.float32)
        return self._model.predict(flat, deterministic=True)[0]


class SelectorPolicy:
    """An SB3 model as a selector's policy in a concept network: its best legal child."""

    def __init__(self, model, agent: str):
        self._model, self._agent = model, agent
        self.num_actions = int(model.action_space.n)

    def select(self, state, legal_actions, world=None):
        del world  # Unused.
        state = np.asarray(state, np.float32)
        legal = np.asarray(legal_actions) > 0
        if self._agent == 'maskable_ppo':
            choice = int(self._model.predict(state, action_masks=legal, deterministic=True)[0])
            return choice, legal.astype(np.float64)
        import torch  # pylint: disable=import-outside-toplevel
        with torch.no_grad():
            q_values = self._model.q_net(torch.as_tensor(state[None])).numpy()[0].astype(np.float64)
        return int(np.argmax(np.where(legal, q_values, -np.inf))), q_values


def evaluate(config: BaselineConfig, model, environment, seed: int, network=None) -> Dict[str, Any]:
    """The deterministic policy's success rate, evaluated as our agents' are; a selector's in `network`
    (built with `selector_network`), the others in their task."""
    if config.is_selector:
        result = evaluation.evaluate_network(network, config.eval_episodes, seed)
        return dict(success_rate=result.activation_success_rate(config.target),
                    task_success_rate=result.success_rate, mean_return=result.mean_return)
    result = evaluation.evaluate_concept(ConceptActor(model, environment.unwrapped.observation_space),
                                         config.target, config.eval_episodes, seed)
    return dict(success_rate=result.success_rate, mean_return=result.mean_return, outcomes=str(result.outcomes))


def selector_network(config: BaselineConfig, model):
    """The two-level network with `model` as the selector's policy (it follows the model as it learns),
    in the evaluation variant for the selector (the other selector masks, as deployed)."""
    keyword = library.policy_keyword('multilevel', config.target)
    return library.build('multilevel', 'learned', invalid_child={config.target: config.evaluation_variant},
                         **{keyword: SelectorPolicy(model, config.agent)})


def _saved_bytes(save) -> np.ndarray:
    """What `save(file)` writes, as bytes in an array."""
    buffer = io.BytesIO()
    save(buffer)
    return np.frombuffer(buffer.getvalue(), dtype=np.uint8)


class _Checkpoint:
    """A library model with its replay buffer as one `agents.checkpointing` file, which holds the run's
    progress too (`runs.ResumableRun` saves it so), so that a kill never parts them."""

    def __init__(self, model, agent: str):
        self.model, self.agent = model, agent

    def _has_replay(self) -> bool:
        return getattr(self.model, 'replay_buffer', None) is not None

    def save(self, path: str, run_state: dict) -> None:
        arrays = {'model_zip': _saved_bytes(self.model.save)}
        if self._has_replay():
            arrays['replay_buffer_pkl'] = _saved_bytes(self.model.save_replay_buffer)
        checkpointing.save(path, agent=f'sb3_{self.agent}', config={}, arrays=arrays,
                           extra={'run_state': run_state})

    @staticmethod
    def load(path: str, agent: str, environment):
        arrays = checkpointing.load(path, agent=f'sb3_{agent}').arrays
        model = _agent_class(agent).load(io.BytesIO(arrays['model_zip'].tobytes()), env=environment, device='cpu')
        if 'replay_buffer_pkl' in arrays:
            model.load_replay_buffer(io.BytesIO(arrays['replay_buffer_pkl'].tobytes()))
        return model


def train_baseline(config: BaselineConfig, out_dir: str, seed: int = 0, command: Optional[str] = None,
                   progress_bar: bool = False) -> Dict[str, Any]:
    """Trains `config.agent` into `out_dir` (`model.zip`, `progress.json`, `evaluations.csv`,
    `learning_curve.png`, `result.json`); returns the result.

    Raises:
      ValueError: `out_dir` holds a run with other settings.
    """
    from stable_baselines3.common import callbacks, logger  # pylint: disable=import-outside-toplevel
    settings = dict(agent=config.agent, target=config.target, seed=seed, eval_every=config.eval_every,
                    eval_episodes=config.eval_episodes)
    if config.is_selector:
        settings['eval_invalid_child'] = config.evaluation_variant
    run = runs.ResumableRun(out_dir, settings, CHECKPOINT_FILE)
    model_path = run.path(MODEL_FILE)
    progress = run.load()
    if progress is None and os.path.exists(model_path):
        raise ValueError(f'{out_dir} holds a {MODEL_FILE} without its {CHECKPOINT_FILE}: a run saved by an '
                         'earlier version, which this one cannot resume; use another output folder')
    environment = make_environment(config, seed)
    if progress is not None:
        model = _Checkpoint.load(run.checkpoint, config.agent, environment)
        print(f'resuming from {run.checkpoint}: {progress["env_steps"]} steps')
    else:
        progress = dict(settings=settings, env_steps=0, decisions=0, evaluations=[], wall_seconds=0.0, commands=[])
        model = _agent_class(config.agent)('MlpPolicy', environment, seed=seeding.derive(seed, 'agent') % 2 ** 31,
                                           device='cpu', verbose=0)
    # The library's own logger would make an empty folder in the temporary directory on every `learn`;
    # the run's figures are ours (`progress.json`).
    model.set_logger(logger.Logger(folder=None, output_formats=[]))
    progress['commands'].append(command or f'train_baseline({config!r}, seed={seed})')
    network = selector_network(config, model) if config.is_selector else None
    clock = [time.perf_counter()]
    bar = progress_bars.bar(total=config.steps, initial=min(progress['env_steps'], config.steps), unit='step',
                            desc=f'{config.agent} {config.target}', disable=not progress_bar)

    def checkpoint():
        now = time.perf_counter()
        progress['wall_seconds'] += now - clock[0]
        clock[0] = now
        run.save(_Checkpoint(model, config.agent), progress, {'evaluations.csv': progress['evaluations']})
        checkpointing.write_atomically(model_path, model.save)

    def evaluate_and_checkpoint():
        figures = evaluate(config, model, environment, seeding.derive(seed, 'evaluation', progress['env_steps']),
                           network)
        progress['evaluations'].append(dict(env_steps=progress['env_steps'], decisions=progress['decisions'],
                                            **figures))
        checkpoint()

    class _Budget(callbacks.BaseCallback):
        """Counts environment steps (a selector's decisions take several), evaluates on the cadence,
        and stops at the budget."""

        def _on_step(self) -> bool:
            infos = self.locals['infos']
            steps = sum(info.get('env_steps', 1) for info in infos)
            progress['decisions'] += len(infos)
            progress['env_steps'] += steps
            bar.update(steps)
            evaluations = progress['evaluations']  # The untrained policy's at least.
            if progress['env_steps'] - evaluations[-1]['env_steps'] >= config.eval_every:
                evaluate_and_checkpoint()
                bar.set_postfix(success=f"{evaluations[-1]['success_rate']:.2f}")
            return progress['env_steps'] < config.steps

    if not progress['evaluations']:
        evaluate_and_checkpoint()  # The untrained policy.
    if progress['env_steps'] < config.steps:
        # The library's schedules (exploration, learning rates) span what is left of the budget; a
        # selector's decisions are fewer than its steps, so its schedules span more than it runs.
        model.learn(total_timesteps=config.steps - progress['env_steps'], callback=_Budget(),
                    reset_num_timesteps=False)
    bar.close()
    if progress['evaluations'][-1]['env_steps'] != progress['env_steps']:
        evaluate_and_checkpoint()
    environment.close()
    evaluations = progress['evaluations']
    first = runs.first_evaluation_reaching(evaluations, runs.SUCCESS_TARGET, keys=('env_steps', 'decisions'))
    result = dict(settings=settings, commands=progress['commands'], env_steps=progress['env_steps'],
                  decisions=progress['decisions'], env_steps_to_95=first and first['env_steps'],
                  final_success_rate=evaluations[-1]['success_rate'],
                  best_success_rate=max(e['success_rate'] for e in evaluations),
                  wall_seconds=progress['wall_seconds'], library_defaults=True, model=model_path)
    runs.write_json_atomically(os.path.join(out_dir, runs.RESULT_FILE), result)
    runs.plot_curve(os.path.join(out_dir, runs.CURVE_FILE), [e['env_steps'] for e in evaluations],
                    {'evaluation success rate': [e['success_rate'] for e in evaluations]},
                    'environment steps', f'{config.agent} on {config.target}, seed {seed}')
    return result
