"""Learning tests: each agent must actually solve a task within a stated budget.

Both run in CI by default (marked `learning`; deselect with -m "not learning").
Fixed seeds; the budgets leave margin over the runs measured when they were written.
"""

import numpy as np
import pytest
from dm_control import suite

from agents import environment_loop
from agents.dqn import agent as dqn_agent
from agents.dqn import config as dqn_config
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
import toy_envs

# TRPO on dm_control cartpole/balance with a 2 s time limit: 200 steps, reward <= 1 per
# step, so returns are at most 200; the initial policy gets about 105-110. With the
# paper's hyperparameters (batch 1024, max KL 0.01) the training return passed 190 after
# ~60-75 updates for seeds 0 and 1 (0.15 s per update on one core).
_CARTPOLE_TIME_LIMIT = 2.0  # Seconds: 200 control steps of 0.01 s.
_TRPO_MAX_UPDATES = 150  # Budget: 153,600 environment steps.
_TRPO_TRAIN_THRESHOLD = 190.0  # Mean return of the last 5 training episodes.
_TRPO_EVAL_THRESHOLD = 185.0  # Mean greedy return over 5 fresh episodes.


def cartpole_balance(seed: int):
    return suite.load('cartpole', 'balance',
                      task_kwargs={'random': seed, 'time_limit': _CARTPOLE_TIME_LIMIT})


@pytest.mark.learning
def test_trpo_learns_cartpole_balance():
    """TRPO reaches a training return of 190/200 within 150 updates; greedy >= 185.

    Training stops at the threshold: with actions clipped to the spec as Baselines
    does, the unbounded Gaussian's mean can later drift outside [-1, 1], where the
    clipped actions carry no gradient signal, so final-iterate returns are noisier.
    """
    agent = trpo_agent.TRPO(cartpole_balance, trpo_config.TRPOConfig(num_workers=0), seed=0)
    returns = []

    def reached(metrics):
        returns.extend(metrics['episode_returns'])
        return len(returns) >= 5 and np.mean(returns[-5:]) >= _TRPO_TRAIN_THRESHOLD

    history = agent.train(_TRPO_MAX_UPDATES * 1024, callback=reached)
    print(f'TRPO: {len(history)} updates ({agent.num_steps} steps), last 5 training '
          f'returns {np.round(returns[-5:], 1).tolist()}, initial {returns[0]:.1f}')
    assert np.mean(returns[-5:]) >= _TRPO_TRAIN_THRESHOLD, (
        f'mean training return {np.mean(returns[-5:]):.1f} after {len(history)} updates')
    loop = environment_loop.EnvironmentLoop(cartpole_balance(1000), agent.actor())
    evaluation = [loop.run_episode()['episode_return'] for _ in range(5)]
    print(f'TRPO greedy evaluation returns: {np.round(evaluation, 1).tolist()}')
    assert np.mean(evaluation) >= _TRPO_EVAL_THRESHOLD
    assert all(m['mean_kl'] <= 1.5 * agent.config.max_kl for m in history)
    agent.close()


# DQN on the 16-cell MaskedChain (tests/agents/toy_envs.py): a random legal policy
# reaches the goal in 3.6% of episodes. With the paper's hyperparameters (epsilon 1 ->
# 0.02 over 10,000 steps, learning from 1,000) the greedy policy found a shortest path
# from ~6,000 steps on (seed 0). A shortest path (15 primitive steps, return 0.98**15
# discounted) uses only RIGHT and JUMP; RIGHT and JUMP discount alike per cell (0.98 vs
# 0.98**2 for two cells), so any mix of them is optimal.
_DQN_BUDGET = 12_000  # Environment steps (decisions).


@pytest.mark.learning
@pytest.mark.parametrize('seed', [0, 1])
def test_dqn_solves_masked_chain(seed):
    env = toy_envs.MaskedChain()
    agent = dqn_agent.DQN(env, dqn_config.DQNConfig(), seed=seed)
    agent.train(env, _DQN_BUDGET)  # The env raises if an illegal action is ever taken.

    greedy = agent.evaluation_actor()
    eval_env = toy_envs.MaskedChain()
    timestep, actions = eval_env.reset(), []
    while not timestep.last():
        actions.append(int(greedy.select_action(timestep.observation)))
        timestep = eval_env.step(actions[-1])
    print(f'DQN seed {seed}: {agent.num_steps} steps, greedy return {timestep.reward}, '
          f'actions {actions}')
    assert timestep.reward == 1.0 and timestep.discount == 0.0  # Reached the goal...
    assert set(actions) <= {eval_env.RIGHT, eval_env.JUMP}  # ...by a shortest path.
