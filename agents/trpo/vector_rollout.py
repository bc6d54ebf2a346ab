"""Several environments stepped in lockstep by one worker, sharing one policy forward pass a step.

A worker with one environment spends about a tenth of each step in its numpy actor (normalizing the
observation, the MLP, the noise, the clip), and an MLP over K observations costs little more than over
one. So a worker may step K environments together: at each step one forward pass gives the K policy
means, and each environment draws its action noise from its own generator. Each environment is a
`workers.Rollout` with the seeds of the worker of its index, keeping its own episodes, its saved state
and its exact resume; the batch is the K rollouts' segments in index order, as K workers would send.

The means of a batched forward pass may differ from one observation's in the last float32 bit (the
matrix product's kernel differs), so the batches are not those of K one-environment workers, though
they are as deterministic: the same seed, worker count and `envs_per_worker` give the same batches.
"""

import time
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from agents import running_stats
from agents.trpo import workers as workers_lib


class VectorRollout:
    """The rollouts of environments `indices`, stepped together; `workers.Rollout`'s interface."""

    def __init__(self, env_factory: workers_lib.EnvFactory, seed: int, indices: Sequence[int],
                 scale_actions: bool = False):
        if not indices:
            raise ValueError('a vector rollout needs at least one environment index')
        self._rollouts: List[workers_lib.Rollout] = []
        try:
            for index in indices:
                self._rollouts.append(workers_lib.Rollout(env_factory, seed, index, scale_actions))
        except BaseException:
            self.close()
            raise

    @property
    def num_envs(self) -> int:
        return len(self._rollouts)

    def collect(self, policy_params: Mapping[str, Any],
                normalizer: Optional[running_stats.NormalizerParams],
                num_steps: int) -> workers_lib.Batch:
        """`num_steps` steps shared by the environments as `workers.split_steps` shares them."""
        shares = workers_lib.split_steps(num_steps, len(self._rollouts))
        segments = [r.begin_segment(policy_params, normalizer, n) for r, n in zip(self._rollouts, shares)]
        means_of = self._rollouts[0].actor.means  # Every rollout's actor holds the same variables.
        for step in range(shares[0]):  # The first rollouts take the remainder: they step longest.
            active = [i for i, n in enumerate(shares) if step < n]
            t = time.perf_counter()
            means = means_of(np.stack([segments[i].observation for i in active]))
            raw_actions = [self._rollouts[i].actor.sample_around(mean) for i, mean in zip(active, means)]
            seconds = (time.perf_counter() - t) / len(active)
            for i, raw_action in zip(active, raw_actions):
                segments[i].actor_seconds += seconds
                self._rollouts[i].step(segments[i], raw_action)
        return workers_lib.concatenate([r.end_segment(s) for r, s in zip(self._rollouts, segments)])

    def state(self) -> List[Dict[str, np.ndarray]]:
        """Each environment's `Rollout.state`, in index order."""
        return [r.state() for r in self._rollouts]

    def restore(self, states: Sequence[Mapping[str, np.ndarray]]) -> None:
        if len(states) != len(self._rollouts):
            raise ValueError(f'{len(states)} saved rollouts for a worker of {len(self._rollouts)} environments')
        for rollout, state in zip(self._rollouts, states):
            rollout.restore(state)

    def close(self) -> None:
        for rollout in self._rollouts:
            rollout.close()
        self._rollouts = []
