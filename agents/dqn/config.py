"""DQN hyperparameters: OpenAI Baselines' deepq with the paper's values.

The paper trained selectors with Baselines DQN, Adam, one worker, "a batch size of 64,
learner memory capacity of 50000 samples, a minimum learner memory threshold of 1000
samples, an exploration probability that decayed from 1 to 0.02 over 10000 steps, a
gamma of 0.98, and a learning rate of 5e-4". The rest are Baselines' defaults, named.
"""

import dataclasses
from typing import Tuple

from tasks.shared import configs


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Configuration of `agents.dqn.DQN`."""
    # Adam step size (paper).
    learning_rate: float = 5e-4
    # Adam epsilon (TensorFlow's AdamOptimizer default, which Baselines uses).
    adam_epsilon: float = 1e-8
    # Transitions per gradient step (paper).
    batch_size: int = 64
    # Replay capacity in transitions (paper: "learner memory capacity").
    replay_capacity: int = 50_000
    # No learning before this many environment steps (paper: "minimum memory threshold").
    learning_starts: int = 1_000
    # Epsilon-greedy: linear from `epsilon_initial` to `epsilon_final` over
    # `epsilon_decay_steps` environment steps, then constant (paper).
    epsilon_initial: float = 1.0
    epsilon_final: float = 0.02
    epsilon_decay_steps: int = 10_000
    # Epsilon of the evaluation actor (Baselines evaluates greedily).
    evaluation_epsilon: float = 0.0
    # Agent discount (paper: 0.98). Only used when `use_env_discount` is False.
    discount: float = 0.98
    # SMDP discounting. True: the target is r + d * Q'(s', argmax Q(s')), where d is the
    # discount the environment hands over *as given* (gamma**k after a k-step option,
    # 0 at termination), so `discount` multiplies nothing. False: d = discount * env
    # discount, as Acme does for environments whose discount is 1 or 0.
    use_env_discount: bool = True
    # Gradient steps every `train_freq` environment steps (Baselines `train_freq`).
    train_freq: int = 1
    # How many gradient steps, each on its own sampled batch, every `train_freq` steps (Baselines: 1;
    # Stable-Baselines3's `gradient_steps`). A selector makes only a few thousand decisions; the main
    # job's selectors take 4 (docs/results.md).
    gradient_steps: int = 1
    # Copy online to target network every this many environment steps (Baselines).
    target_update_period: int = 500
    # Double Q-learning targets (van Hasselt et al., 2016; Baselines `double_q`).
    double_q: bool = True
    # Huber loss threshold (Baselines `huber_loss`, delta 1).
    huber_delta: float = 1.0
    # Each gradient tensor is clipped to this L2 norm (Baselines `grad_norm_clipping`).
    grad_norm_clip: float = 10.0
    # Q-network hidden sizes, relu. Baselines' `mlp` default is [64]; we use two layers.
    hidden_sizes: Tuple[int, ...] = (64, 64)
    # Keep the replay buffer in checkpoints so a killed run resumes exactly.
    checkpoint_replay: bool = True

    FIELD_BOUNDS = dict(
        learning_rate=configs.POSITIVE, adam_epsilon=configs.POSITIVE, batch_size=configs.COUNT,
        replay_capacity=configs.COUNT, learning_starts=configs.at_least(0),
        epsilon_initial=configs.UNIT_INTERVAL, epsilon_final=configs.UNIT_INTERVAL,
        epsilon_decay_steps=configs.at_least(0), evaluation_epsilon=configs.UNIT_INTERVAL,
        discount=configs.UNIT_INTERVAL, train_freq=configs.COUNT, gradient_steps=configs.COUNT,
        target_update_period=configs.COUNT, huber_delta=configs.POSITIVE, grad_norm_clip=configs.POSITIVE,
        hidden_sizes=configs.COUNT)

    def __post_init__(self):
        configs.check_fields(self)
        if not self.hidden_sizes:
            raise ValueError('`hidden_sizes` must hold at least one layer size, got ()')

    def epsilon(self, step: int) -> float:
        """Baselines' `LinearSchedule` value after `step` environment steps."""
        if self.epsilon_decay_steps == 0:
            return self.epsilon_final
        fraction = step / self.epsilon_decay_steps
        if fraction >= 1.0:
            return self.epsilon_final
        return self.epsilon_initial + fraction * (self.epsilon_final - self.epsilon_initial)
