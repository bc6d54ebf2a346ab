"""Trains a concept network's root selector with DQN over frozen children, through the hierarchical loop.

  python -m launch.train_selector --network multilevel --concepts scripted \
      --max-env-steps 22000 --seed 0 --out runs/selector --json runs/selector/result.json

As in the paper, every 50 training episodes the greedy policy is evaluated on 10 episodes. Training uses
the paper's no-op variant for children chosen outside their validity region (`--invalid-child noop`,
the default: the selector learns from those choices what each child's region is) or masks; evaluation,
like deployment, masks such children out unless `--eval-invalid-child noop`. The x-axis is
training transitions (environment steps of training episodes only); evaluation transitions are counted
apart. Outputs in OUT: `metrics.csv`, `learning_curve.png`, `dqn.npz` (the checkpoint) and
`progress.json`; a killed run started again with the same OUT resumes from its last evaluation. The
JSON holds `env_steps_to_95` and `decisions_to_95` (the first evaluation at 95% success or better, null
if none), `env_steps`, `decisions`, `final_success_rate` and the agent's share of wall time.
"""

import argparse
import dataclasses
import os
import time

import tqdm

from agents.dqn import agent as dqn_agent
from agents.dqn import config as dqn_config
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from launch import common
import tasks

EVAL_EVERY_EPISODES = 50  # Paper: ten test episodes for every 50 training episodes.
EVAL_EPISODES = 10
SUCCESS_TARGET = 0.95
_EVAL_SEED_OFFSET = 10_000  # Evaluation episodes draw their starts from a separate seed.


def evaluate(network_name, concept_source, invalid_child, policy, seed, episodes):
    """Greedy episodes of the network with `policy` at its root: (success rate, mean return, steps)."""
    network = library.build(network_name, concept_source, root_policy=policy, invalid_child=invalid_child)
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    successes, returns = 0, 0.0
    for _ in range(episodes):
        summary = loop.run_episode()
        successes += summary.success
        returns += summary.episode_return
    return successes / episodes, returns / episodes, loop.env_steps


def run_training_episode(environment, agent):
    timestep = environment.reset()
    agent.observe_first(timestep)
    while not timestep.last():
        action = agent.select_action(timestep.observation)
        timestep = environment.step(action)
        agent.observe(action, timestep)
        agent.update()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--network', choices=library.NETWORKS, default='multilevel')
    parser.add_argument('--concepts', choices=library.CONCEPT_SOURCES, default='scripted')
    parser.add_argument('--max-env-steps', type=int, default=22_000)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', required=True)
    parser.add_argument('--json', default=None, help='results JSON (default OUT/result.json)')
    parser.add_argument('--eval-every', type=int, default=EVAL_EVERY_EPISODES, help='training episodes')
    parser.add_argument('--eval-episodes', type=int, default=EVAL_EPISODES)
    parser.add_argument('--invalid-child', choices=('mask', 'noop'), default='noop',
                        help="in training, let children outside their validity region be chosen and "
                             "answer with one no-op step (the paper's variant, the default), or mask "
                             'them out of the choice')
    parser.add_argument('--eval-invalid-child', choices=('mask', 'noop'), default='mask',
                        help='how evaluation episodes treat children outside their validity region: '
                             'a deployed network masks them out by default')
    parser.add_argument('--stop-at-target', action='store_true',
                        help='stop at the first evaluation that reaches 95%% success')
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    if args.max_env_steps <= 0:
        parser.error('--max-env-steps must be positive')
    os.makedirs(args.out, exist_ok=True)
    json_path = args.json or os.path.join(args.out, 'result.json')
    checkpoint = os.path.join(args.out, 'dqn.npz')
    progress_path = os.path.join(args.out, 'progress.json')
    settings = dict(network=args.network, concepts=args.concepts, invalid_child=args.invalid_child,
                    eval_invalid_child=args.eval_invalid_child, seed=args.seed)

    # Selectors other than the root keep their fixed rules.
    network = library.build(args.network, args.concepts, invalid_child=args.invalid_child)
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=args.seed),
                                      keep_trace=False)
    environment = hierarchy.SelectorEnvironment(loop)
    config = dqn_config.DQNConfig()
    agent = dqn_agent.DQN(environment, config, seed=args.seed)
    policy = learned.DQNSelectorPolicy(agent)
    progress = dict(settings=settings, episodes=0, env_steps=0, decisions=0, eval_env_steps=0,
                    evaluations=[], agent_seconds=0.0, wall_seconds=0.0)
    try:
        stored = common.load_progress(progress_path, settings, checkpoint)
    except ValueError as e:
        parser.error(str(e))
    if stored is not None:
        agent.restore(checkpoint)
        progress = stored
        loop.env_steps = progress['env_steps']
        loop.decisions[network.root] = progress['decisions']
        print(f'resuming from {checkpoint}: {progress["episodes"]} episodes, {progress["env_steps"]} '
              f'transitions')

    def record_evaluation():
        policy.refresh()
        start = time.perf_counter()
        rate, mean_return, steps = evaluate(args.network, args.concepts, args.eval_invalid_child, policy,
                                            args.seed + _EVAL_SEED_OFFSET + progress['episodes'],
                                            args.eval_episodes)
        progress['eval_env_steps'] += steps
        progress['evaluations'].append(dict(
            episodes=progress['episodes'], env_steps=progress['env_steps'],
            decisions=progress['decisions'], success_rate=rate, mean_return=mean_return,
            epsilon=agent.epsilon(), eval_seconds=time.perf_counter() - start))
        agent.save(checkpoint)
        common.write_json_atomically(progress_path, progress)
        common.write_csv(os.path.join(args.out, 'metrics.csv'), progress['evaluations'])
        return rate

    bar = tqdm.tqdm(total=args.max_env_steps, initial=min(progress['env_steps'], args.max_env_steps),
                    unit='step', desc=f'{args.network} selector', disable=args.no_progress)
    start = time.perf_counter()
    agent_before = sum(agent.timing.values())
    reached = any(e['success_rate'] >= SUCCESS_TARGET for e in progress['evaluations'])
    while progress['env_steps'] < args.max_env_steps and not (args.stop_at_target and reached):
        run_training_episode(environment, agent)
        progress['episodes'] += 1
        bar.update(loop.env_steps - progress['env_steps'])
        progress['env_steps'] = loop.env_steps
        progress['decisions'] = loop.decisions[network.root]
        if progress['episodes'] % args.eval_every == 0:
            progress['agent_seconds'] += sum(agent.timing.values()) - agent_before
            agent_before = sum(agent.timing.values())
            progress['wall_seconds'] += time.perf_counter() - start
            start = time.perf_counter()
            rate = record_evaluation()
            reached = reached or rate >= SUCCESS_TARGET
            bar.set_postfix(success=f'{rate:.2f}', eps=f'{agent.epsilon():.2f}')
    bar.close()
    progress['agent_seconds'] += sum(agent.timing.values()) - agent_before
    progress['wall_seconds'] += time.perf_counter() - start
    if not progress['evaluations'] or progress['evaluations'][-1]['episodes'] != progress['episodes']:
        record_evaluation()

    evaluations = progress['evaluations']
    first = next((e for e in evaluations if e['success_rate'] >= SUCCESS_TARGET), None)
    result = dict(
        **settings, env_steps_to_95=first and first['env_steps'], decisions_to_95=first and first['decisions'],
        env_steps=progress['env_steps'], decisions=progress['decisions'], episodes=progress['episodes'],
        eval_env_steps=progress['eval_env_steps'], final_success_rate=evaluations[-1]['success_rate'],
        agent_share_of_wall_time=progress['agent_seconds'] / max(progress['wall_seconds'], 1e-9),
        wall_seconds=progress['wall_seconds'], dqn_config=dataclasses.asdict(config))
    common.write_json_atomically(json_path, result)
    common.plot_curve(os.path.join(args.out, 'learning_curve.png'),
                      [e['env_steps'] for e in evaluations],
                      {'evaluation success rate': [e['success_rate'] for e in evaluations]},
                      'training transitions', f'{args.network} selector (DQN), seed {args.seed}')
    print(f'env_steps_to_95={result["env_steps_to_95"]} decisions_to_95={result["decisions_to_95"]} '
          f'final_success_rate={result["final_success_rate"]:.2f} env_steps={result["env_steps"]} '
          f'decisions={result["decisions"]} eval_env_steps={result["eval_env_steps"]}')
    print(f'agent share of wall time: {100 * result["agent_share_of_wall_time"]:.1f}% '
          f'(DQN acting and learning against the hierarchical loop and physics)')
    print(f'outputs: {json_path}, {os.path.join(args.out, "metrics.csv")}, '
          f'{os.path.join(args.out, "learning_curve.png")}, {checkpoint}')
    return result


if __name__ == '__main__':
    main()
