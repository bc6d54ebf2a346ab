"""Where an environment step's time goes: physics, our per-step Python, composer's hooks, the policy.

`profile_task` runs a task with uniformly random actions, as `cnrl_suite.benchmark` does, with a timer
around each part of the step: the physics call, composer's hook dispatch, the action's check and write,
the world snapshot, the concept's features, its terminals and reward, the observation dict, the rest of
`step` (the `TimeStep` and its bookkeeping) and the resets. Each part's time is exclusive: a part timed
inside another (the snapshot inside the after-step hook) is counted once, in itself. The shipped
policy of a control concept is timed once a step too, on a state vector of its size, as a separate
line: acting is part of every training and evaluation step, though not of the environment's.

The timers cost about a microsecond a call, a few per cent of a step, so the profile's total is a little
above an untimed step's: read shares, and take rates from `benchmark.benchmark_tasks`.
"""

import collections
import os
import time
from typing import Dict

import numpy as np

from cnrl_suite import learned
import tasks

PARTS = ('physics', 'composer hooks', 'action', 'world snapshot', 'features', 'terminals', 'reward',
         'observation dict', 'step (rest)', 'reset')
POLICY = 'policy'
IK = 'ik solve'


class _ExclusiveTimers:
    """Timers around methods that count each call's time less the time of timed calls inside it.

    Inside a call whose label is opaque (the reset), nested timed calls are counted but not timed apart:
    all its time is its own.
    """

    def __init__(self, opaque=(), clock=time.perf_counter):
        self._clock = clock
        self.seconds = collections.defaultdict(float)
        self.calls = collections.defaultdict(int)
        self._stack = []  # [label, seconds of timed calls inside it]
        self._opaque = set(opaque)

    def wrap(self, owner, name: str, label: str) -> None:
        """Replaces `owner.name` with a timed call of the same method, on this instance only."""
        method = getattr(owner, name)

        def timed(*args, **kwargs):
            if self._stack and self._stack[-1][0] in self._opaque:
                self.calls[label] += 1
                return method(*args, **kwargs)
            self._stack.append([label, 0.0])
            start = self._clock()
            try:
                return method(*args, **kwargs)
            finally:
                elapsed = self._clock() - start
                _, inner = self._stack.pop()
                self.seconds[label] += elapsed - inner
                self.calls[label] += 1
                if self._stack:
                    self._stack[-1][1] += elapsed

        setattr(owner, name, timed)


class _HookProxy:
    """composer's hook dispatcher (whose `__slots__` refuse a timed method) behind an object that
    forwards everything to it, so that its methods can be timed."""

    def __init__(self, hooks):
        self._hooks = hooks

    def __getattr__(self, name):
        return getattr(self._hooks, name)


def _shipped_policy(name: str, weights_dir: str):
    """The shipped deterministic policy of control concept `name`, or None where none ships."""
    path = os.path.join(weights_dir, f'{name}.npz')
    if name not in learned.CONTROL_CONCEPTS or not os.path.exists(path):
        return None
    definition = tasks.load(name, **learned.trained_overrides(weights_dir, name)).task.definition
    return learned.load_trpo_policy(path, definition)


def profile_task(name: str, steps: int = 3000, seed: int = 0,
                 weights_dir: str = learned.WEIGHTS_DIR) -> Dict[str, object]:
    """Microseconds per control step of each part of `name`'s environment step (resets spread over
    the steps), with random actions.

    Returns {'us_per_step': {part: us}, 'share': {part: share of the step}, 'total_us': us,
    'policy_us': us or None, 'resets': count, 'ik_solves_per_reset': the start poses' IK solves (a
    start whose IK misses is drawn again), 'steps': steps}.
    """
    if name not in tasks.TASKS:
        raise ValueError(f'unknown task {name!r}; valid tasks are {", ".join(tasks.TASKS)}')
    if steps <= 0:
        raise ValueError(f'`steps` must be positive, got {steps}')
    random_state = np.random.RandomState(seed)
    env = tasks.load(name, seed=seed)
    try:
        policy = _shipped_policy(name, weights_dir)
        env.reset()  # Builds the observation updater that is timed below.
        task = env.task
        timers = _ExclusiveTimers(opaque=('reset',))
        timers.wrap(env, 'step', 'step (rest)')
        timers.wrap(env, 'reset', 'reset')
        timers.wrap(env, '_step_physics', 'physics')
        env._hooks = hooks = _HookProxy(env._hooks)  # pylint: disable=protected-access
        timers.wrap(hooks, 'before_step', 'composer hooks')
        timers.wrap(hooks, 'after_step', 'composer hooks')
        timers.wrap(task, 'after_step', 'composer hooks')
        timers.wrap(task, 'before_step', 'action')
        timers.wrap(task.world, 'snapshot', 'world snapshot')
        timers.wrap(task, 'features', 'features')
        timers.wrap(task.definition, 'outcome', 'terminals')
        for method in ('get_reward', 'get_discount', 'should_terminate_episode'):
            timers.wrap(task, method, 'reward')
        updater = env._observation_updater  # pylint: disable=protected-access
        for method in ('prepare_for_next_control_step', 'update', 'get_observation'):
            timers.wrap(updater, method, 'observation dict')
        if policy is not None:
            timers.wrap(policy, '__call__', POLICY)
        timers.wrap(task.poser, 'solve_with_error', IK)  # Inside the reset: counted, its time the reset's.
        spec = env.action_spec()
        actions = random_state.uniform(spec.minimum, spec.maximum, size=(steps,) + spec.shape)
        if policy is not None:
            state = random_state.standard_normal(policy.observation_spec.shape)
        timestep = env.reset()
        for action in actions:
            if policy is not None:  # Its cost does not depend on the values, only on their size.
                policy.__call__(state)
            timestep = env.step(action)
            if timestep.last():
                timestep = env.reset()
        resets = timers.calls['reset']
    finally:
        env.close()
    us = {part: 1e6 * timers.seconds[part] / steps for part in PARTS}
    total = sum(us.values())
    return dict(us_per_step=us, share={part: value / total for part, value in us.items()}, total_us=total,
                policy_us=1e6 * timers.seconds[POLICY] / steps if policy is not None else None,
                resets=resets, ik_solves_per_reset=timers.calls[IK] / max(resets, 1), steps=steps)


def python_share(profile: Dict[str, object]) -> float:
    """The share of the step that is not the physics call: what per-step Python costs."""
    return 1.0 - profile['share']['physics']


def format_profiles(profiles: Dict[str, Dict[str, object]]) -> str:
    """A table of each task's parts in us per step and share of the step, tasks as columns."""
    names = list(profiles)
    lines = [f'{"us per control step":>20} ' + ' '.join(f'{n:>22}' for n in names)]
    for part in PARTS:
        cells = [f'{p["us_per_step"][part]:8.1f} ({100 * p["share"][part]:4.1f}%)' for p in profiles.values()]
        lines.append(f'{part:>20} ' + ' '.join(f'{c:>22}' for c in cells))
    lines.append(f'{"step total":>20} ' + ' '.join(f'{p["total_us"]:>22.1f}' for p in profiles.values()))
    lines.append(f'{"not physics":>20} ' + ' '.join(f'{100 * python_share(p):>21.1f}%' for p in profiles.values()))
    policy = ['-' if p['policy_us'] is None else f'{p["policy_us"]:.1f}' for p in profiles.values()]
    lines.append(f'{"shipped policy":>20} ' + ' '.join(f'{c:>22}' for c in policy))
    lines.append(f'{"resets":>20} ' + ' '.join(f'{p["resets"]:>22}' for p in profiles.values()))
    lines.append(f'{"IK solves a reset":>20} ' + ' '.join(f'{p["ik_solves_per_reset"]:>22.2f}'
                                                        for p in profiles.values()))
    return '\n'.join(lines)
