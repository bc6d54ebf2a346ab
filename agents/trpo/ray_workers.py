"""Rollout workers as Ray actors: the same rollouts as local processes, on any machine of a cluster.

Each actor owns one `workers.Rollout` (one environment, one numpy actor), built from the same seeds as
the local worker of that index, so for the same seed and worker count the batches, and so the learner
and its checkpoints, are bit for bit those of `LocalProcessWorkers`. The policy's parameters are put in
Ray's object store once per batch and read by every actor.

A worker whose process or node dies is replaced by a new actor with new environment and action-noise
seeds (`workers.worker_seeds`, next generation), which collects the lost segment again; the batch lists
it in `restarted_workers`. A worker that dies `max_restarts` times, or whose rollout raises, stops the
run with the reason.
"""

from typing import Any, List, Mapping, Optional

import numpy as np

from agents import ray_runtime
from agents.trpo import workers as workers_lib


class _RolloutActor:
    """The remote side: one rollout, serving the `RolloutWorkers` calls."""

    def __init__(self, env_factory, seed: int, index: int, scale_actions: bool, generation: int):
        self._rollout = workers_lib.Rollout(env_factory, seed, index, scale_actions, generation)

    def collect(self, variables, num_steps: int):
        policy_params, normalizer = variables
        return self._rollout.collect(policy_params, normalizer, num_steps)

    def state(self):
        return self._rollout.state()

    def restore(self, state):
        self._rollout.restore(state)

    def close(self):
        self._rollout.close()


class RayWorkers(workers_lib.RolloutWorkers):
    """`num_workers` Ray actors, one CPU each, on the cluster at `address` (see `ray_runtime.connect`).

    Args:
      env_factory: picklable `env_factory(seed) -> dm_env.Environment`, importable on every node.
      seed, num_workers, scale_actions: as `LocalProcessWorkers`.
      address: the Ray cluster to join when this process has not joined one.
      max_restarts: how many times each worker may die and be replaced before the run stops.
    """

    def __init__(self, env_factory: workers_lib.EnvFactory, seed: int, num_workers: int,
                 scale_actions: bool = False, address: Optional[str] = None, max_restarts: int = 3):
        if num_workers < 1:
            raise ValueError(f'`num_workers` must be >= 1, got {num_workers!r}')
        if max_restarts < 0:
            raise ValueError(f'`max_restarts` must be >= 0, got {max_restarts!r}')
        self._ray = ray_runtime.connect(address)
        self._remote = self._ray.remote(num_cpus=1, max_restarts=0)(_RolloutActor)
        self._arguments = (env_factory, seed, scale_actions)
        self._max_restarts = max_restarts
        self._generations = [0] * num_workers
        self._actors = [self._start(i) for i in range(num_workers)]
        try:
            self._ask('state', [()] * num_workers)  # Waits until every environment is built.
        except BaseException:
            self.close()
            raise

    def _start(self, index: int):
        env_factory, seed, scale_actions = self._arguments
        return self._remote.remote(env_factory, seed, index, scale_actions, self._generations[index])

    def _replace(self, index: int, error: Exception) -> None:
        """A new actor for worker `index`, with the next generation's seeds."""
        if self._generations[index] >= self._max_restarts:
            raise RuntimeError(f'rollout worker {index} died {self._generations[index] + 1} times, more than '
                               f'max_restarts={self._max_restarts}: {error}') from error
        self._ray.kill(self._actors[index], no_restart=True)
        self._generations[index] += 1
        self._actors[index] = self._start(index)

    @property
    def num_workers(self) -> int:
        return len(self._actors)

    @property
    def restarts(self) -> List[int]:
        """How many times each worker was replaced."""
        return list(self._generations)

    def _get(self, index: int, reference):
        try:
            return self._ray.get(reference)
        except self._ray.exceptions.RayTaskError as e:
            raise RuntimeError(f'rollout worker {index} failed:\n{e}') from e

    def _ask(self, method: str, arguments: List[tuple]) -> list:
        """Calls `method` on every actor, then gathers every answer before raising any error."""
        if not self._actors:
            raise RuntimeError('workers are closed')
        references = [getattr(actor, method).remote(*args) for actor, args in zip(self._actors, arguments)]
        results, errors = [], []
        for index, reference in enumerate(references):
            try:
                results.append(self._get(index, reference))
            except (RuntimeError, self._ray.exceptions.RayActorError) as e:
                errors.append(e)
        if errors:
            error = errors[0]
            if isinstance(error, self._ray.exceptions.RayActorError):
                raise RuntimeError(f'a rollout worker died: {error}') from error
            raise error
        return results

    def collect(self, policy_params: Mapping[str, Any], normalizer, num_steps: int) -> workers_lib.Batch:
        if not self._actors:
            raise RuntimeError('workers are closed')
        shares = workers_lib.split_steps(num_steps, len(self._actors))
        variables = self._ray.put((policy_params, normalizer))
        references = [actor.collect.remote(variables, share) for actor, share in zip(self._actors, shares)]
        segments, restarted, errors = [], [], []
        for index, (reference, share) in enumerate(zip(references, shares)):
            try:
                while True:
                    try:
                        segments.append(self._get(index, reference))
                        break
                    except self._ray.exceptions.RayActorError as e:
                        self._replace(index, e)
                        restarted.append(index)
                        reference = self._actors[index].collect.remote(variables, share)
            except RuntimeError as e:
                errors.append(e)  # Every segment is gathered before raising.
        if errors:
            raise errors[0]
        for index in set(restarted):
            segments[index] = segments[index]._replace(
                restarted_workers=np.full(restarted.count(index), index, np.int64))
        return workers_lib.concatenate(segments)

    def state(self):
        return self._ask('state', [()] * len(self._actors))

    def restore(self, states):
        self._check_count(states)
        self._ask('restore', [(dict(state),) for state in states])

    def close(self):
        for actor in self._actors:
            try:
                self._ray.get(actor.close.remote(), timeout=10)
            except Exception:  # pylint: disable=broad-except
                pass  # A dead actor has nothing left to close.
            self._ray.kill(actor, no_restart=True)
        self._actors = []
