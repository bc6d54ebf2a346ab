"""TRPO hyperparameters: OpenAI Baselines' trpo_mpi, with the paper's values.

The paper (Sec. "Training", concept-network-rl.tex) trained control concepts with
Baselines' parallel TRPO, "default hyperparameters, including a batch size of 1024,
a maximum KL divergence of 0.01, a gamma of 0.99, and a step size of 1e-3" (the value
function's Adam step size), with 16 workers. The remaining values are trpo_mpi's
defaults, named here so nothing is hidden.
"""

import dataclasses
import os
from typing import Tuple

from tasks.shared import configs


@dataclasses.dataclass(frozen=True)
class TRPOConfig:
    """Configuration of `agents.trpo.TRPO`."""
    # Trust region: the largest mean KL(old || new) a policy step may reach (paper).
    max_kl: float = 0.01
    # Discount factor (paper); multiplies the environment's per-step discount.
    discount: float = 0.99
    # GAE lambda (Baselines `lam`).
    gae_lambda: float = 0.98
    # Environment steps collected per update, summed over workers. The paper's 1024 is Baselines'
    # per-worker horizon: trpo_mpi averages the gradient over its 16 MPI workers, 16,384 steps per
    # update. Ours is 1024 in all (a larger batch: docs/experiments.md, "What Lift needed").
    timesteps_per_batch: int = 1024
    # Conjugate gradient iterations solving F x = g (Baselines `cg_iters`).
    cg_iters: int = 10
    # Damping added to the Fisher-vector product: (F + damping I) v (Baselines).
    cg_damping: float = 1e-2
    # Use every k-th sample of the batch for Fisher-vector products (Baselines: 5).
    fisher_subsample: int = 5
    # Line search: try step sizes 1, 1/2, ..., 1/2**(n-1) of the full step (Baselines: 10).
    line_search_steps: int = 10
    # Accept a step only if its mean KL <= this * max_kl (Baselines: 1.5).
    line_search_kl_factor: float = 1.5
    # Entropy bonus coefficient in the surrogate (Baselines `entcoeff`).
    entropy_coeff: float = 0.0
    # Standardize advantages over the batch before the policy step (Baselines does).
    standardize_advantages: bool = True
    # Value function: Adam step size (paper: 1e-3).
    value_learning_rate: float = 1e-3
    # Value function: epochs over the batch per update (Baselines `vf_iters`).
    value_epochs: int = 3
    # Value function: minibatch size; the last partial minibatch is dropped (Baselines).
    value_minibatch_size: int = 64
    # Initial log standard deviation of the Gaussian policy (Baselines: 0, std 1 in action units,
    # which for JACO's 0.63 rad/s arm joints is exploration at full speed).
    initial_log_std: float = 0.0
    # Act in [-1, 1] per action dimension, mapped onto the spec's bounds (as Acme's agents do), so that
    # exploration is the same fraction of every joint's range (Baselines: False, spec units).
    scale_actions: bool = False
    # The episodes' time limit in steps, shown to the value function only as the time left,
    # 1 - t / limit, with the limit then ending the value's MDP (Pardo et al., 2018, "Time limits in
    # reinforcement learning"). 0 (Baselines) keeps it blind to time. Our subtasks' rewards decay with
    # t to 0 at a 50-step limit that their states do not show, so a blind value averages over t.
    value_time_limit: int = 0
    # Hidden layer sizes of both policy and value MLPs, tanh (Baselines `MlpPolicy`).
    hidden_sizes: Tuple[int, ...] = (64, 64)
    # Normalize observations with running mean/std and clip to [-5, 5] (Baselines).
    normalize_observations: bool = True
    # Rollout worker processes; 0 or 1 steps the environment in this process.
    num_workers: int = dataclasses.field(default_factory=lambda: os.cpu_count() or 1)
    # Environments each worker steps in lockstep, their policy means from one forward pass
    # (`agents.trpo.vector_rollout`); num_workers * envs_per_worker environments in all. Baselines: 1.
    envs_per_worker: int = 1

    FIELD_BOUNDS = dict(
        max_kl=configs.POSITIVE, discount=configs.UNIT_INTERVAL, gae_lambda=configs.UNIT_INTERVAL,
        timesteps_per_batch=configs.COUNT, cg_iters=configs.COUNT, cg_damping=configs.NON_NEGATIVE,
        fisher_subsample=configs.COUNT, line_search_steps=configs.COUNT,
        line_search_kl_factor=configs.POSITIVE, entropy_coeff=configs.NON_NEGATIVE,
        value_learning_rate=configs.POSITIVE, value_epochs=configs.COUNT, value_minibatch_size=configs.COUNT,
        initial_log_std=configs.between(-20.0, 2.0), value_time_limit=configs.at_least(0),
        hidden_sizes=configs.COUNT, num_workers=configs.at_least(0),
        envs_per_worker=configs.COUNT)

    def __post_init__(self):
        configs.check_fields(self)
        if self.value_minibatch_size > self.timesteps_per_batch:
            raise ValueError(
                f'`value_minibatch_size` ({self.value_minibatch_size}) exceeds '
                f'`timesteps_per_batch` ({self.timesteps_per_batch})')
        if not self.hidden_sizes:
            raise ValueError('`hidden_sizes` must hold at least one layer size, got ()')
