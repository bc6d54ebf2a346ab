"""Rollout workers: environments stepped by numpy actors, in-process or in processes.

The learner only sees the abstract `RolloutWorkers` (`collect(...) -> Batch`,
`close()`), so a distributed engine (`agents.trpo.ray_workers`: Ray actors) replaces the
local process pool without touching the learner. Each worker owns one environment, made in the
worker by a picklable `env_factory(seed) -> dm_env.Environment`, and keeps its state
across `collect` calls: like Baselines, episodes run on across batches.

A batch concatenates the workers' segments in worker order; each segment's last step
is marked as an end so GAE neither leaks across segments nor drops its bootstrap.
"""

import abc
import json
import multiprocessing
import time
import traceback
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence

import dm_env
import numpy as np

from agents import observations as observations_lib
from agents import running_stats
from agents.trpo import actor as trpo_actor

EnvFactory = Callable[[int], dm_env.Environment]


class Batch(NamedTuple):
    """T transitions; per-step arrays have leading axis T, observations are raw."""
    observations: np.ndarray  # (T, obs) float32, state acted in.
    actions: np.ndarray  # (T, act) float32, unclipped policy samples.
    rewards: np.ndarray  # (T,) float32.
    discounts: np.ndarray  # (T,) float32, environment discount (0 = termination).
    next_observations: np.ndarray  # (T, obs) successor; an episode's final state at ends.
    ends: np.ndarray  # (T,) bool, episode or segment ends after step t.
    truncations: np.ndarray  # (T,) bool, episode hit LAST with discount > 0 (time limit).
    terminations: np.ndarray  # (T,) bool, episode hit LAST with discount 0.
    steps: np.ndarray  # (T,) int64, the action's step within its episode, 0 the first.
    episode_returns: np.ndarray  # (E,) float64, episodes that finished in this batch.
    episode_lengths: np.ndarray  # (E,) int64.
    restarted_workers: np.ndarray  # (R,) int64, workers that died and were replaced for this batch.
    environment_seconds: float  # Summed over workers: env.step/reset.
    actor_seconds: float  # Summed over workers: numpy policy sampling.


def concatenate(batches: Sequence[Batch]) -> Batch:
    """Joins segments in order; timings add up."""
    fields = {}
    for name in Batch._fields:
        values = [getattr(b, name) for b in batches]
        fields[name] = (float(sum(values)) if name.endswith('_seconds')
                        else np.concatenate(values))
    return Batch(**fields)


def split_steps(num_steps: int, num_workers: int) -> List[int]:
    """Near-equal shares of `num_steps`, the first workers taking the remainder."""
    if num_steps < num_workers:
        raise ValueError(f'`num_steps` ({num_steps}) must be >= the number of workers '
                         f'({num_workers})')
    return [num_steps // num_workers + (i < num_steps % num_workers)
            for i in range(num_workers)]


def worker_seeds(seed: int, index: int, generation: int = 0):
    """(environment seed, actor seed) of worker `index`, independent streams; a worker restarted after
    it died (`generation` 1, 2, ...) draws new ones, so that it does not repeat its first episodes."""
    entropy = [seed, index] if generation == 0 else [seed, index, generation]
    env_seed, actor_seed = np.random.SeedSequence(entropy).generate_state(2)
    return int(env_seed), int(actor_seed)


class Segment:
    """One rollout's steps of a batch while they are collected (`Rollout.begin_segment` to `end_segment`)."""

    def __init__(self, num_steps: int, observation_size: int, action_size: int):
        self.filled = 0
        self.observation: Optional[np.ndarray] = None  # The state the next step acts in, flat.
        self.observations = np.empty((num_steps, observation_size), np.float32)
        self.next_observations = np.empty_like(self.observations)
        self.actions = np.empty((num_steps, action_size), np.float32)
        self.rewards = np.empty(num_steps, np.float32)
        self.discounts = np.empty(num_steps, np.float32)
        self.ends = np.zeros(num_steps, bool)
        self.truncations = np.zeros(num_steps, bool)
        self.terminations = np.zeros(num_steps, bool)
        self.steps = np.empty(num_steps, np.int64)
        self.episode_returns: List[float] = []
        self.episode_lengths: List[int] = []
        self.environment_seconds = 0.0
        self.actor_seconds = 0.0

    @property
    def full(self) -> bool:
        return self.filled == len(self.rewards)


class Rollout:
    """One environment and one numpy actor; the unit every worker kind runs."""

    def __init__(self, env_factory: EnvFactory, seed: int, index: int, scale_actions: bool = False,
                 generation: int = 0):
        env_seed, self._actor_seed = worker_seeds(seed, index, generation)
        self._scale_actions = scale_actions
        self._env = env_factory(env_seed)
        self._observation_spec = self._env.observation_spec()
        self._action_spec = self._env.action_spec()
        self._keys = observations_lib.observation_keys(self._observation_spec)
        self._observation_size = observations_lib.observation_size(self._observation_spec)
        self._actor: Optional[trpo_actor.TRPOActor] = None
        self._actor_rng_state = None  # Restored before the actor exists: applied when it is made.
        self._timestep: Optional[dm_env.TimeStep] = None
        self._episode_return = 0.0
        self._episode_length = 0
        self._episode_start = None  # The environment's `episode_start_state` before this episode.
        self._episode_actions: List[np.ndarray] = []

    def _reset(self) -> dm_env.TimeStep:
        save_start = getattr(self._env, 'episode_start_state', None)
        self._episode_start = save_start() if save_start is not None else None
        self._episode_actions = []
        return self._env.reset()

    def state(self) -> Dict[str, np.ndarray]:
        """Everything this rollout will draw from, as named arrays: its environment's state before the
        running episode began, the actions taken in it since, and the action noise's generator.

        `restore` in a fresh rollout of the same environment replays that episode, so that the next
        `collect` gives what this one's would have. An environment without `episode_start_state`
        (and `set_episode_start_state`) cannot be replayed: its rollout starts a new episode instead.
        """
        arrays = {'started': np.array(self._timestep is not None and self._episode_start is not None)}
        rng_state = self._actor.rng.bit_generator.state if self._actor is not None else self._actor_rng_state
        if rng_state is not None:
            arrays['actor_rng'] = np.array(json.dumps(rng_state))
        if not arrays['started']:
            return arrays
        arrays.update({f'episode_start/{k}': v for k, v in self._episode_start.items()})
        arrays['actions'] = np.array(self._episode_actions, np.float64).reshape(
            len(self._episode_actions), -1 if self._episode_actions else 0)
        arrays['episode_return'] = np.array(self._episode_return)
        arrays['episode_length'] = np.array(self._episode_length)
        return arrays

    def restore(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Continues from what `state` returned: replays the running episode's actions.

        Raises:
          RuntimeError: the replayed episode differs from the saved one (a nondeterministic
            environment, or another task).
        """
        if 'actor_rng' in arrays:
            self._actor_rng_state = json.loads(str(arrays['actor_rng']))
            if self._actor is not None:
                self._actor.rng.bit_generator.state = self._actor_rng_state
        if not bool(arrays['started']):
            return
        self._env.set_episode_start_state(
            {k[len('episode_start/'):]: v for k, v in arrays.items() if k.startswith('episode_start/')})
        self._timestep = self._reset()
        episode_return = 0.0
        for action in arrays['actions']:
            self._timestep = self._env.step(action)
            self._episode_actions.append(action)
            episode_return += float(self._timestep.reward)
            if self._timestep.last():
                raise RuntimeError('replaying the running episode ended it early: the environment is '
                                   'not the one saved, or not deterministic')
        if episode_return != float(arrays['episode_return']):
            raise RuntimeError(f'replaying the running episode returned {episode_return!r}, saved '
                               f'{float(arrays["episode_return"])!r}: the environment is not the one saved, '
                               'or not deterministic')
        self._episode_return = episode_return
        self._episode_length = int(arrays['episode_length'])

    def collect(self, policy_params: Mapping[str, Any],
                normalizer: Optional[running_stats.NormalizerParams],
                num_steps: int) -> Batch:
        """Steps the environment `num_steps` times with the given policy."""
        segment = self.begin_segment(policy_params, normalizer, num_steps)
        for _ in range(num_steps):
            t = time.perf_counter()
            raw_action = self._actor.sample(segment.observation)
            segment.actor_seconds += time.perf_counter() - t
            self.step(segment, raw_action)
        return self.end_segment(segment)

    @property
    def actor(self) -> Optional[trpo_actor.TRPOActor]:
        """The numpy actor, made at the first segment; None before it."""
        return self._actor

    def begin_segment(self, policy_params: Mapping[str, Any],
                      normalizer: Optional[running_stats.NormalizerParams],
                      num_steps: int) -> Segment:
        """A segment of `num_steps` steps to fill with `step`, acting with these variables; the
        environment is reset if no episode runs. `collect` is begin, `num_steps` steps, end."""
        if self._actor is None:
            self._actor = trpo_actor.TRPOActor(policy_params, normalizer,
                                               self._observation_spec, self._action_spec,
                                               seed=self._actor_seed,
                                               scale_actions=self._scale_actions)
            if self._actor_rng_state is not None:
                self._actor.rng.bit_generator.state = self._actor_rng_state
        else:
            self._actor.set_variables(policy_params, normalizer)
        segment = Segment(num_steps, self._observation_size, int(np.prod(self._action_spec.shape)))
        if self._timestep is None:
            t = time.perf_counter()
            self._timestep = self._reset()
            segment.environment_seconds += time.perf_counter() - t
        segment.observation = self._flatten(self._timestep.observation)
        return segment

    def _flatten(self, observation) -> np.ndarray:
        return observations_lib.flatten_observation(observation, self._keys)

    def step(self, segment: Segment, raw_action: np.ndarray) -> None:
        """Takes the policy's unclipped sample `raw_action` in the environment and records the step;
        an episode that ends is reset, and `segment.observation` is the next state acted in."""
        i = segment.filled
        t = time.perf_counter()
        action = self._actor.clip(raw_action)
        timestep = self._env.step(action)
        segment.environment_seconds += time.perf_counter() - t
        self._episode_actions.append(action)

        next_obs = self._flatten(timestep.observation)
        segment.observations[i] = segment.observation
        segment.steps[i] = self._episode_length
        segment.actions[i] = raw_action.ravel()
        segment.rewards[i] = timestep.reward
        segment.discounts[i] = timestep.discount
        segment.next_observations[i] = next_obs
        self._episode_return += float(timestep.reward)
        self._episode_length += 1
        if timestep.last():
            segment.ends[i] = True
            segment.terminations[i] = timestep.discount == 0
            segment.truncations[i] = not segment.terminations[i]
            segment.episode_returns.append(self._episode_return)
            segment.episode_lengths.append(self._episode_length)
            self._episode_return, self._episode_length = 0.0, 0
            t = time.perf_counter()
            timestep = self._reset()
            segment.environment_seconds += time.perf_counter() - t
            next_obs = self._flatten(timestep.observation)
        self._timestep = timestep
        segment.observation = next_obs
        segment.filled += 1

    @staticmethod
    def end_segment(segment: Segment) -> Batch:
        """The filled segment as a `Batch`, its last step marked as an end."""
        if not segment.full:
            raise RuntimeError(f'the segment holds {segment.filled} of its {len(segment.rewards)} steps')
        segment.ends[-1] = True  # Segment end: bootstrap from next_observations[-1].
        return Batch(segment.observations, segment.actions, segment.rewards, segment.discounts,
                     segment.next_observations, segment.ends, segment.truncations, segment.terminations,
                     segment.steps, np.asarray(segment.episode_returns, np.float64),
                     np.asarray(segment.episode_lengths, np.int64), np.zeros(0, np.int64),
                     segment.environment_seconds, segment.actor_seconds)

    def close(self) -> None:
        self._env.close()


class RolloutWorkers(abc.ABC):
    """Where rollouts happen; the learner's only view of its environments."""

    @property
    @abc.abstractmethod
    def num_workers(self) -> int:
        """Environments these workers step, each with its own seeds and saved `Rollout.state`."""

    @property
    def num_processes(self) -> int:
        """Workers that step at the same time (processes, actors); `num_workers` environments share them."""
        return self.num_workers

    @abc.abstractmethod
    def collect(self, policy_params: Mapping[str, Any],
                normalizer: Optional[running_stats.NormalizerParams],
                num_steps: int) -> Batch:
        """Runs all workers with these (numpy) variables for `num_steps` steps in total."""

    @abc.abstractmethod
    def state(self) -> List[Dict[str, np.ndarray]]:
        """Each worker's `Rollout.state`, in worker order."""

    @abc.abstractmethod
    def restore(self, states: Sequence[Mapping[str, np.ndarray]]) -> None:
        """Each worker continues from its `Rollout.state` (as many states as workers)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Releases environments and processes."""

    def _check_count(self, states) -> None:
        if len(states) != self.num_workers:
            raise ValueError(f'{len(states)} saved rollouts for {self.num_workers} workers: resume with '
                             'as many workers as the run had')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def make_rollout(env_factory: EnvFactory, seed: int, worker: int, scale_actions: bool = False,
                 envs_per_worker: int = 1):
    """Worker `worker`'s rollout: its environment (`Rollout`), or with `envs_per_worker` K > 1 the K
    environments worker * K to worker * K + K - 1 stepped in lockstep (`vector_rollout.VectorRollout`)."""
    if envs_per_worker < 1:
        raise ValueError(f'`envs_per_worker` must be >= 1, got {envs_per_worker!r}')
    if envs_per_worker == 1:
        return Rollout(env_factory, seed, worker, scale_actions)
    from agents.trpo import vector_rollout  # pylint: disable=import-outside-toplevel  (it builds on Rollout)
    first = worker * envs_per_worker
    return vector_rollout.VectorRollout(env_factory, seed, range(first, first + envs_per_worker), scale_actions)


def rollout_states(rollout) -> List[Dict[str, np.ndarray]]:
    """A worker's rollout's states, one per environment (a `VectorRollout` already lists its own)."""
    return [rollout.state()] if isinstance(rollout, Rollout) else rollout.state()


def restore_rollout(rollout, states: Sequence[Mapping[str, np.ndarray]]) -> None:
    """Restores what `rollout_states` returned."""
    rollout.restore(states[0] if isinstance(rollout, Rollout) else states)


class InProcessWorkers(RolloutWorkers):
    """`num_envs` workers stepped one after another in this process, each with `envs_per_worker`
    environments in lockstep (`make_rollout`).

    Produces the same batches as `LocalProcessWorkers` with as many workers, environments per worker
    and the same seed; used for tests and single-core runs.
    """

    def __init__(self, env_factory: EnvFactory, seed: int, num_envs: int = 1, scale_actions: bool = False,
                 envs_per_worker: int = 1):
        if num_envs < 1:
            raise ValueError(f'`num_envs` must be >= 1, got {num_envs!r}')
        self._envs_per_worker = envs_per_worker
        self._rollouts = []
        try:
            for i in range(num_envs):
                self._rollouts.append(make_rollout(env_factory, seed, i, scale_actions, envs_per_worker))
        except BaseException:
            self.close()
            raise

    @property
    def num_workers(self) -> int:
        return len(self._rollouts) * self._envs_per_worker

    @property
    def num_processes(self) -> int:
        return 1

    def collect(self, policy_params, normalizer, num_steps):
        shares = split_steps(num_steps, len(self._rollouts))
        return concatenate([r.collect(policy_params, normalizer, n)
                            for r, n in zip(self._rollouts, shares)])

    def state(self):
        return [state for r in self._rollouts for state in rollout_states(r)]

    def restore(self, states):
        self._check_count(states)
        k = self._envs_per_worker
        for i, rollout in enumerate(self._rollouts):
            restore_rollout(rollout, states[i * k:(i + 1) * k])

    def close(self):
        for rollout in self._rollouts:
            rollout.close()
        self._rollouts = []


def _worker_main(conn, env_factory: EnvFactory, seed: int, index: int, scale_actions: bool,
                 envs_per_worker: int = 1) -> None:
    """Serves ('collect', args) / ('close', None) requests over a pipe."""
    try:
        rollout = make_rollout(env_factory, seed, index, scale_actions, envs_per_worker)
        conn.send(('ready', None))
    except Exception:  # pylint: disable=broad-except
        conn.send(('error', traceback.format_exc()))
        return
    while True:
        try:
            command, payload = conn.recv()
        except EOFError:  # Parent went away.
            break
        if command == 'close':
            break
        try:
            if command == 'state':
                conn.send(('ok', rollout_states(rollout)))
            elif command == 'restore':
                conn.send(('ok', restore_rollout(rollout, payload)))
            else:
                conn.send(('ok', rollout.collect(*payload)))
        except Exception:  # pylint: disable=broad-except
            conn.send(('error', traceback.format_exc()))
    rollout.close()
    conn.close()


class LocalProcessWorkers(RolloutWorkers):
    """One process per worker, each owning an environment (or `envs_per_worker` environments stepped
    in lockstep, `make_rollout`), talking over pipes.

    Uses a 'spawn' (default) or 'forkserver' context: forking a process that has
    initialized jax's thread pools is unsafe. `env_factory` must be picklable
    (a module-level function or a `functools.partial` of one).
    """

    def __init__(self, env_factory: EnvFactory, seed: int, num_workers: int,
                 start_method: str = 'spawn', scale_actions: bool = False, envs_per_worker: int = 1):
        if num_workers < 1:
            raise ValueError(f'`num_workers` must be >= 1, got {num_workers!r}')
        if start_method not in ('spawn', 'forkserver'):
            raise ValueError(f"`start_method` must be 'spawn' or 'forkserver', got "
                             f'{start_method!r}')
        if envs_per_worker < 1:
            raise ValueError(f'`envs_per_worker` must be >= 1, got {envs_per_worker!r}')
        self._envs_per_worker = envs_per_worker
        context = multiprocessing.get_context(start_method)
        self._conns, self._processes = [], []
        for i in range(num_workers):
            parent_conn, child_conn = context.Pipe()
            process = context.Process(target=_worker_main,
                                      args=(child_conn, env_factory, seed, i, scale_actions, envs_per_worker),
                                      daemon=True)
            process.start()
            child_conn.close()
            self._conns.append(parent_conn)
            self._processes.append(process)
        try:
            for i in range(num_workers):
                self._receive(i)
        except BaseException:
            self.close()
            raise

    @property
    def num_workers(self) -> int:
        return len(self._conns) * self._envs_per_worker

    @property
    def num_processes(self) -> int:
        return len(self._conns)

    def _receive(self, index: int):
        try:
            status, payload = self._conns[index].recv()
        except EOFError as e:
            raise RuntimeError(f'rollout worker {index} died '
                               f'(exit code {self._processes[index].exitcode})') from e
        if status == 'error':
            raise RuntimeError(f'rollout worker {index} failed:\n{payload}')
        return payload

    def collect(self, policy_params, normalizer, num_steps):
        shares = split_steps(num_steps, len(self._conns) or 1)
        return concatenate(self._ask([('collect', (policy_params, normalizer, share)) for share in shares]))

    def state(self):
        return [state for states in self._ask([('state', None)] * len(self._conns)) for state in states]

    def restore(self, states):
        self._check_count(states)
        k = self._envs_per_worker
        self._ask([('restore', [dict(state) for state in states[i * k:(i + 1) * k]])
                   for i in range(len(self._conns))])

    def _ask(self, requests):
        """Sends each worker its request, then gathers every answer before raising any error."""
        if not self._conns:
            raise RuntimeError('workers are closed')
        for conn, request in zip(self._conns, requests):
            conn.send(request)
        results, errors = [], []
        for i in range(len(self._conns)):  # Drain every pipe before raising.
            try:
                results.append(self._receive(i))
            except RuntimeError as e:
                errors.append(e)
        if errors:
            raise errors[0]
        return results

    def close(self):
        for conn in self._conns:
            try:
                conn.send(('close', None))
            except (BrokenPipeError, OSError):
                pass
        for process in self._processes:
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
                process.join()
        for conn in self._conns:
            conn.close()
        self._conns, self._processes = [], []
