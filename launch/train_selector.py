"""Trains a concept network's selector with DQN over frozen children, through the hierarchical loop.

  python -m launch.train_selector --network multilevel --concepts scripted \
      --max-env-steps 22000 --seed 0 --out runs/selector --json runs/selector/result.json

As in the paper, every 50 training episodes the greedy policy is evaluated on 10 episodes. Training uses
the paper's no-op variant for children chosen outside their validity region (`--invalid-child noop`,
the default: the selector learns from those choices what each child's region is) or masks; the other
selectors, frozen, mask such children as deployed ones do. Such a choice costs the trained selector
`--invalid-choice-penalty` (0.1) of its best step reward (0 is the paper's). Evaluations use the no-op
variant too (`--eval-invalid-child noop`, the default), so that a selector is judged by the choices it
learned: with masks most choices are forced, and an untrained selector already succeeds as often as
the fixed rule; `--eval-invalid-child mask` evaluates as a deployed network runs. The x-axis is
training transitions (environment steps of training episodes only); evaluation transitions are counted
apart. Outputs in OUT: `metrics.csv`, `learning_curve.png`, `dqn.npz` (the checkpoint) and
`progress.json`; a killed run started again with the same OUT resumes from its last evaluation. The
JSON holds `env_steps_to_95` and `decisions_to_95` (the first evaluation at 95% success or better, null
if none), `env_steps`, `decisions`, `final_success_rate` and the agent's share of wall time.

The paper trained each selector after its children, so the multilevel network's Grasp comes first:

  python -m launch.train_selector --network multilevel --concepts learned --selector grasp \
      --dqn learning_starts=100 --dqn epsilon_decay_steps=500 --dqn target_update_period=100 \
      --max-env-steps 22000 --seed 0 --out runs/grasp-selector
  python -m launch.train_selector --network multilevel --concepts learned \
      --grasp-checkpoint runs/grasp-selector/dqn.npz --seed 0 --out runs/selector

Training Grasp, the root acts by its rule; every environment step of those episodes counts as a
transition, and the success rate is the share of Grasp's activations that lifted the prism (the task's
success rate is recorded beside it). In 22,000 transitions Grasp makes 1,300-4,200 decisions, and
with DQN's paper settings (1,000 decisions before learning, exploration decayed over 10,000) it would
still explore at epsilon 0.59 or more at the end: `--dqn learning_starts=100 --dqn
epsilon_decay_steps=500 --dqn target_update_period=100` scales them to that budget. The root makes a
few thousand; with those flags and `--dqn gradient_steps=4` (four gradient steps per decision) it
reached 95% at its first or second evaluation in 10 seeds of 10, 7 at the first (README). `--dqn
FIELD=VALUE` is part of the run's settings.
"""

import argparse
import dataclasses
import os
import time

import tqdm

from agents import checkpointing
from agents.dqn import agent as dqn_agent
from agents.dqn import config as dqn_config
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from launch import common
from launch import evaluate as evaluate_module
import tasks
from tasks.shared import configs
from tasks.shared.concept import Outcome

EVAL_EVERY_EPISODES = 50  # Paper: ten test episodes for every 50 training episodes.
EVAL_EPISODES = 10
SUCCESS_TARGET = 0.95
_EVAL_SEED_OFFSET = 10_000  # Evaluation episodes draw their starts from a separate seed.
# Choice: a choice outside the child's region costs 10% of the selector's best step reward. With the
# paper's 0 the wasted step costs only 1 - gamma of the choice's value, and none of 3 root seeds
# reached 95% of its no-op evaluations in 22,000 transitions; with 0.1, 7 of 10 did (README).
INVALID_CHOICE_PENALTY = 0.1


def evaluate(network_name, concept_source, invalid_child, policies, selector, seed, episodes,
             regions='deployment'):
    """Greedy episodes of the network with `policies` (`library.build` keyword arguments) on its
    selectors: (the share of `selector`'s activations that succeeded, the task's success rate, mean
    return, steps). For the root the two rates are the same."""
    network = library.build(network_name, concept_source, invalid_child=invalid_child, regions=regions,
                            **policies)
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    successes, returns, activations, activation_successes = 0, 0.0, 0, 0
    for _ in range(episodes):
        summary = loop.run_episode()
        successes += summary.success
        returns += summary.episode_return
        ends = [t for t in loop.last_terminations if t.concept == selector]  # One advance: the episode.
        activations += len(ends)
        activation_successes += sum(t.reason is Outcome.SUCCESS for t in ends)
    return (activation_successes / max(activations, 1), successes / episodes, returns / episodes,
            loop.env_steps)


def _curves(evaluations, selector):
    curves = {f'{selector} success rate (evaluation)': [e['success_rate'] for e in evaluations]}
    if selector != library.ROOT:
        curves['task success rate (evaluation)'] = [e.get('task_success_rate') for e in evaluations]
    return curves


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
    parser.add_argument('--invalid-choice-penalty', type=float, default=INVALID_CHOICE_PENALTY,
                        help="no-op variant: the reward a choice outside the child's region costs, as a "
                             "share of the selector's best step reward (0 is the paper's: only the "
                             "wasted step's discount)")
    parser.add_argument('--eval-invalid-child', choices=('mask', 'noop'), default='noop',
                        help='how evaluation episodes treat children outside their validity region: '
                             "as in training, the paper's no-op (the default: with masks most choices "
                             'are forced and an untrained selector already succeeds), or masked out, as '
                             'a deployed network does')
    evaluate_module.add_regions_argument(parser)
    parser.add_argument('--stop-at-target', action='store_true',
                        help='stop at the first evaluation that reaches 95%% success')
    parser.add_argument('--selector', default=library.ROOT,
                        help=f'the selector to train (default the root, {library.ROOT}; in the '
                             f'multilevel network also {library.GRASP}); the others act by their rules '
                             'or checkpoints')
    parser.add_argument('--grasp-checkpoint', default=None,
                        help='multilevel, training the root: a trained Grasp selector (train_selector '
                             '--selector grasp), frozen, as the paper trained each selector after its '
                             'children')
    parser.add_argument('--dqn', action='append', default=[], metavar='KEY=VALUE',
                        help='override a DQNConfig field (repeatable), e.g. learning_starts=200')
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    if args.max_env_steps <= 0:
        parser.error('--max-env-steps must be positive')
    if not args.invalid_choice_penalty >= 0:
        parser.error('--invalid-choice-penalty must be 0 or more')
    try:
        dqn_overrides = common.parse_overrides(args.dqn)
        config = configs.with_overrides(dqn_config.DQNConfig, dqn_overrides)
        library.policy_keyword(args.network, args.selector)
        if args.grasp_checkpoint and args.selector == library.GRASP:
            raise ValueError('--grasp-checkpoint gives a trained Grasp to the root; it cannot also be '
                             'the selector being trained')
        frozen = evaluate_module.selector_policies({library.GRASP: args.grasp_checkpoint}, args.network,
                                                   args.concepts, 'mask')
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    os.makedirs(args.out, exist_ok=True)
    json_path = args.json or os.path.join(args.out, 'result.json')
    checkpoint = os.path.join(args.out, 'dqn.npz')
    progress_path = os.path.join(args.out, 'progress.json')
    settings = dict(network=args.network, concepts=args.concepts, invalid_child=args.invalid_child,
                    invalid_choice_penalty=args.invalid_choice_penalty,
                    eval_invalid_child=args.eval_invalid_child, regions=args.regions, seed=args.seed)
    if args.selector != library.ROOT:  # Only where they differ from the default, so that runs from
        settings['selector'] = args.selector  # before these options resume.
    if args.grasp_checkpoint:
        settings['grasp_checkpoint'] = os.path.abspath(args.grasp_checkpoint)
    if dqn_overrides:
        settings['dqn_overrides'] = dqn_overrides
    for name, default in (('eval_every', EVAL_EVERY_EPISODES), ('eval_episodes', EVAL_EPISODES)):
        if getattr(args, name) != default:  # The first evaluation at 95% depends on them.
            settings[name] = getattr(args, name)

    # Selectors other than the one trained keep their fixed rules, or the frozen checkpoint given, and
    # act as deployed, masking children outside their regions; only the trained one may pick those.
    network = library.build(args.network, args.concepts, invalid_child={args.selector: args.invalid_child},
                            regions=args.regions, **frozen)
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=args.seed),
                                      keep_trace=False, invalid_choice_penalty=args.invalid_choice_penalty)
    environment = hierarchy.SelectorEnvironment(loop, args.selector)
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
        loop.decisions[args.selector] = progress['decisions']
        print(f'resuming from {checkpoint}: {progress["episodes"]} episodes, {progress["env_steps"]} '
              f'transitions')

    def record_evaluation():
        policy.refresh()
        start = time.perf_counter()
        policies = dict(frozen, **{library.policy_keyword(args.network, args.selector): policy})
        rate, task_rate, mean_return, steps = evaluate(
            args.network, args.concepts, args.eval_invalid_child, policies, args.selector,
            args.seed + _EVAL_SEED_OFFSET + progress['episodes'], args.eval_episodes, args.regions)
        progress['eval_env_steps'] += steps
        progress['evaluations'].append(dict(
            episodes=progress['episodes'], env_steps=progress['env_steps'],
            decisions=progress['decisions'], success_rate=rate, task_success_rate=task_rate,
            mean_return=mean_return,
            epsilon=agent.epsilon(), eval_seconds=time.perf_counter() - start))
        agent.save(checkpoint)
        common.write_json_atomically(progress_path, progress)
        common.write_csv(os.path.join(args.out, 'metrics.csv'), progress['evaluations'])
        return rate

    bar = tqdm.tqdm(total=args.max_env_steps, initial=min(progress['env_steps'], args.max_env_steps),
                    unit='step', desc=f'{args.network} {args.selector} selector', disable=args.no_progress)
    start = time.perf_counter()
    agent_before = sum(agent.timing.values())
    reached = any(e['success_rate'] >= SUCCESS_TARGET for e in progress['evaluations'])
    while progress['env_steps'] < args.max_env_steps and not (args.stop_at_target and reached):
        run_training_episode(environment, agent)
        progress['episodes'] += 1
        bar.update(loop.env_steps - progress['env_steps'])
        progress['env_steps'] = loop.env_steps
        progress['decisions'] = loop.decisions[args.selector]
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
        settings, selector=args.selector, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
        env_steps_to_95=first and first['env_steps'],
        decisions_to_95=first and first['decisions'],
        env_steps=progress['env_steps'], decisions=progress['decisions'], episodes=progress['episodes'],
        eval_env_steps=progress['eval_env_steps'], final_success_rate=evaluations[-1]['success_rate'],
        final_task_success_rate=evaluations[-1].get('task_success_rate'),
        agent_share_of_wall_time=progress['agent_seconds'] / max(progress['wall_seconds'], 1e-9),
        wall_seconds=progress['wall_seconds'], dqn_config=dataclasses.asdict(config))
    common.write_json_atomically(json_path, result)
    common.plot_curve(os.path.join(args.out, 'learning_curve.png'),
                      [e['env_steps'] for e in evaluations],
                      _curves(evaluations, args.selector),
                      'training transitions', f'{args.network} {args.selector} selector (DQN), seed {args.seed}')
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
