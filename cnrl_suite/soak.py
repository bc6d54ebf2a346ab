"""A soak test of the tasks and the network: many seeded episodes, every step checked.

`soak(policy, episodes, seed)` runs `episodes` episodes of every task with `policy` acting (random
actions, the scripted controllers or the shipped learned policies; random actions in the full task
too), and, for the scripted and learned concepts, `episodes` episodes of the two-level network on the
full task. Each step's observation and reward are checked, and each episode's length and MuJoCo's
warning counters; an exception ends its episode, is counted with its type and message, and the soak
goes on in a fresh environment. Start states whose IK missed are drawn again (part of the start
distribution, not a fault) and counted.
"""

import collections
import dataclasses
from typing import Dict, List

import dm_env
import numpy as np

from cnrl_suite import baselines
from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import seeding
import tasks
from tasks.shared import configs

POLICIES = baselines.POLICIES
NETWORK = 'network'  # The row of the two-level network's episodes.
_PROBLEMS = ('exceptions', 'non_finite', 'reward_out_of_bounds', 'mujoco_warnings', 'past_step_limit')
_REWARD_TOLERANCE = 1e-9


@dataclasses.dataclass
class SoakCounts:
    """What the episodes of one task (or of the network) met."""
    episodes: int = 0
    steps: int = 0
    exceptions: int = 0  # Episodes an exception ended (their first messages in `messages`).
    non_finite: int = 0  # Steps whose observation or reward held NaN or inf.
    reward_out_of_bounds: int = 0  # Steps whose reward lay outside the task's reward bounds.
    mujoco_warnings: int = 0  # Episodes after which MuJoCo's warning counters were not zero.
    past_step_limit: int = 0  # Episodes that ran past their task's step limit.
    start_redraws: int = 0  # Start states drawn again because their IK missed (not a problem).
    messages: List[str] = dataclasses.field(default_factory=list)

    @property
    def problems(self) -> int:
        return sum(getattr(self, name) for name in _PROBLEMS)


class _CheckedEnvironment:
    """`environment`, with every step's observation and reward checked into `counts`."""

    def __init__(self, environment, counts: SoakCounts):
        self._environment, self._counts = environment, counts
        self._low, self._high = environment.task.definition.reward_bounds()
        self.episode_steps = 0

    def __getattr__(self, name):
        return getattr(self._environment, name)

    def reset(self) -> dm_env.TimeStep:
        timestep = self._environment.reset()
        self.episode_steps = 0
        self._check(timestep)
        return timestep

    def step(self, action) -> dm_env.TimeStep:
        timestep = self._environment.step(action)
        self.episode_steps += 1
        self._counts.steps += 1
        self._check(timestep)
        reward = timestep.reward
        if reward is not None and not (self._low - _REWARD_TOLERANCE <= reward <= self._high + _REWARD_TOLERANCE):
            self._counts.reward_out_of_bounds += 1
        return timestep

    def _check(self, timestep) -> None:
        values = [np.asarray(v, np.float64).ravel() for v in timestep.observation.values()
                  if np.asarray(v).dtype.kind == 'f']
        if timestep.reward is not None:
            values.append(np.array([timestep.reward], np.float64))
        if not np.isfinite(np.concatenate(values)).all():
            self._counts.non_finite += 1

    def end_episode(self, step_limit: int) -> None:
        """Counts what the finished episode left: MuJoCo warnings and its length."""
        self._counts.episodes += 1
        if int(np.sum(self._environment.physics.data.warning.number)):
            self._counts.mujoco_warnings += 1
        if self.episode_steps > step_limit:
            self._counts.past_step_limit += 1


def _run_episodes(episodes: int, open_environment) -> SoakCounts:
    """Runs `episodes` episodes; `open_environment(episode, counts)` returns a checked environment and
    a function running one episode in it, and is called again with the next episode after an
    exception (a fresh environment, seeded by that episode)."""
    counts, environment = SoakCounts(), None
    for episode in range(episodes):
        if environment is None:
            environment, run_episode = open_environment(episode, counts)
        try:
            run_episode()
            environment.end_episode(environment.task.definition.step_limit)
        except Exception as error:  # pylint: disable=broad-except
            counts.episodes += 1
            counts.exceptions += 1
            if len(counts.messages) < 10:
                counts.messages.append(f'{type(error).__name__}: {error}')
            counts.start_redraws += environment.start_redraws
            environment.close()
            environment = None
    if environment is not None:
        counts.start_redraws += environment.start_redraws
        environment.close()
    return counts


def _soak_task(task: str, policy: str, episodes: int, seed: int) -> SoakCounts:
    overrides = baselines.learned_overrides(task) if policy == 'learned' else {}

    def open_environment(episode, counts):
        raw = tasks.load(task, seed=seeding.derive(seed, 'environment', tasks.TASKS.index(task), episode),
                         **overrides)
        environment = _CheckedEnvironment(raw, counts)
        actor = baselines.subtask_actor(task, policy, raw, seed)

        def run_episode():
            timestep = environment.reset()
            actor.observe_first(timestep)
            while not timestep.last():
                timestep = environment.step(actor.select_action(timestep.observation))

        return environment, run_episode

    return _run_episodes(episodes, open_environment)


def _soak_network(concepts: str, episodes: int, seed: int) -> SoakCounts:
    network = library.build('multilevel', concepts)

    def open_environment(episode, counts):
        raw = tasks.load('grasp_and_stack', seed=seeding.derive(seed, 'environment', len(tasks.TASKS), episode))
        environment = _CheckedEnvironment(raw, counts)
        loop = hierarchy.HierarchicalLoop(network, environment, keep_trace=False)
        return environment, loop.run_episode

    return _run_episodes(episodes, open_environment)


def soak(policy: str, episodes: int, seed: int = 0) -> Dict[str, SoakCounts]:
    """{task or `NETWORK`: counts} over `episodes` episodes of each task (and of the network for the
    scripted and learned concepts) with `policy` acting."""
    if policy not in POLICIES:
        raise ValueError(f'`policy` must be one of {", ".join(POLICIES)}, got {policy!r}')
    configs.check_count(episodes, 'episodes')
    results = collections.OrderedDict()
    for task in tasks.TASKS:
        if task == 'grasp_and_stack' and policy != 'random':
            continue  # The concepts act in the full task through the network.
        results[task] = _soak_task(task, policy, episodes, seed)
    if policy != 'random':
        results[NETWORK] = _soak_network(policy, episodes, seed)
    return results


def format_table(results: Dict[str, SoakCounts]) -> str:
    """A markdown table of the counts, a row per task."""
    columns = ('episodes', 'steps') + _PROBLEMS + ('start_redraws',)
    lines = ['| | ' + ' | '.join(c.replace('_', ' ') for c in columns) + ' |',
             '|---' * (len(columns) + 1) + '|']
    for name, counts in results.items():
        lines.append(f'| `{name}` | ' + ' | '.join(f'{getattr(counts, c):,}' for c in columns) + ' |')
    for name, counts in results.items():
        lines += [f'{name}: {message}' for message in counts.messages]
    return '\n'.join(lines)


def total_problems(results: Dict[str, SoakCounts]) -> int:
    return sum(counts.problems for counts in results.values())

