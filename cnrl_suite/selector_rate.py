"""A selector's DQN training throughput against its environment's own rate, measured side by side.

A selector's environment is its SMDP over the whole network on the full task
(`training.selector.training_environment`): each decision runs the chosen child, control concepts'
policies on the physics or another selector over them, until it ends. Its own rate is that
environment driven by uniformly random choices among the actions it offers, with nothing learned and
nothing evaluated: what training would cost with a free agent. A DQN training run of the same config
adds acting, replay, gradient steps and checkpoints, and its evaluations every `eval_every` episodes.
Its rate is counted two ways: training transitions per second with the evaluations' seconds left out
(the throughput a longer budget sees), and per second of the whole run.
"""

import dataclasses
import statistics
import tempfile
import time
from typing import Dict, Optional

import numpy as np

from agents.dqn import config as dqn_config
from cnrl_suite.training import runs
from cnrl_suite.training import selector as selector_training


def random_choice_rate(config: selector_training.SelectorTrainingConfig, env_steps: int, seed: int) -> float:
    """Environment steps/s of the selector's SMDP driven by uniformly random choices among its legal
    actions for at least `env_steps` steps, resets included (built and reset once before the clock)."""
    environment = selector_training.training_environment(config, seed)
    loop = environment.loop
    random_state = np.random.default_rng(seed)
    try:
        timestep = environment.reset()
        first = loop.env_steps
        start = time.perf_counter()
        while loop.env_steps - first < env_steps:
            if timestep.last():
                timestep = environment.reset()
                continue
            legal = np.flatnonzero(timestep.observation['legal_actions'])
            timestep = environment.step(random_state.choice(legal))
        seconds = time.perf_counter() - start
    finally:
        loop.environment.close()
    return (loop.env_steps - first) / seconds


def training_rate(config: selector_training.SelectorTrainingConfig, dqn: dqn_config.DQNConfig,
                  seed: int) -> Dict[str, float]:
    """A DQN training run of `config` (its `max_env_steps`) in a scratch folder: its transitions per
    second without and with the evaluations, and where its time went (`SelectorTrainingResult.time_split`)."""
    with tempfile.TemporaryDirectory() as out_dir:
        result = selector_training.train_selector(config, dqn, out_dir=out_dir, seed=seed)
    evaluation_seconds = sum(e['eval_seconds'] for e in result.evaluations)
    return dict(samples_per_second=result.env_steps / (result.wall_seconds - evaluation_seconds),
                samples_per_second_with_evaluations=result.env_steps / result.wall_seconds,
                env_steps=result.env_steps, time_split=result.time_split)


def compare(config: selector_training.SelectorTrainingConfig, dqn: Optional[dqn_config.DQNConfig] = None,
            rounds: int = 3, seed: int = 0) -> dict:
    """`rounds` alternating rounds of a training run and the random-choice rate over as many steps;
    each figure the median over the rounds, and each round's ratio of training to random choices."""
    if rounds <= 0:
        raise ValueError(f'`rounds` must be positive, got {rounds}')
    dqn = dqn if dqn is not None else dqn_config.DQNConfig()
    trained, randomly, ratios = [], [], []
    for _ in range(rounds):
        trained.append(training_rate(config, dqn, seed))
        randomly.append(random_choice_rate(config, trained[-1]['env_steps'], seed))
        ratios.append(trained[-1]['samples_per_second'] / randomly[-1])
    median = lambda key: statistics.median(t[key] for t in trained)
    split = {name: statistics.median(t['time_split'][name] for t in trained) for name in trained[0]['time_split']}
    return dict(config=dataclasses.asdict(config), dqn_overrides=runs.changed_fields(dqn, dqn_config.DQNConfig()),
                rounds=rounds,
                samples_per_second=median('samples_per_second'),
                samples_per_second_with_evaluations=median('samples_per_second_with_evaluations'),
                random_choice_steps_per_second=statistics.median(randomly),
                training_to_random=statistics.median(ratios), round_ratios=ratios,
                with_evaluations_to_random=statistics.median(
                    t['samples_per_second_with_evaluations'] / r for t, r in zip(trained, randomly)),
                time_split=split)


def format_comparison(figures: dict) -> str:
    split = ', '.join(f'{name} {100 * share:.1f}%' for name, share in figures['time_split'].items())
    rounds = ', '.join(f'{r:.2f}' for r in figures['round_ratios'])
    return '\n'.join([
        f'training: {figures["samples_per_second"]:.0f} transitions/s without its evaluations, '
        f'{figures["samples_per_second_with_evaluations"]:.0f} with them',
        f'random choices in the same environment: {figures["random_choice_steps_per_second"]:.0f} steps/s',
        f'training / random choices: {figures["training_to_random"]:.3f} (rounds {rounds}); '
        f'with its evaluations {figures["with_evaluations_to_random"]:.3f}',
        f'training wall time: {split} (medians over {figures["rounds"]} rounds)'])
