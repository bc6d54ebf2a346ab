"""Evaluates a concept network on randomized grasp-and-stack episodes.

  python -m launch.evaluate --network multilevel --concepts scripted --episodes 100 --seed 0 \
      --json runs/eval.json [--selector-checkpoint runs/selector/dqn.npz] \
      [--grasp-checkpoint runs/grasp-selector/dqn.npz]

Prints a summary and writes JSON with `episodes`, `successes`, `success_rate`, `env_steps`, `failures`
(counts by reason), per-concept activation counts and steps, decisions per selector, and
`failed_episodes`: each failure's index in the run, its cause and every activation that ended in it, so
that `python -m launch.record ... --seed S --episode K` can put exactly that episode on a timeline.
Selectors act by their fixed rules unless a `train_selector` DQN checkpoint is given for them (the
root's, and in the multilevel network Grasp's).
"""

import argparse
import collections
import time

import tqdm

from agents import checkpointing
from cnrl_suite import classical
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from launch import common
import tasks
from tasks.shared.concept import Outcome


def selector_policies(checkpoints, network_name, concept_source, invalid_child) -> dict:
    """`library.build` keyword arguments that give each selector in `checkpoints` ({name: path}) the
    greedy DQN policy of its `train_selector` checkpoint; selectors left out keep their fixed rules."""
    from agents.dqn import agent as dqn_agent  # pylint: disable=g-import-not-at-top
    from cnrl_suite import learned  # pylint: disable=g-import-not-at-top
    given = {selector: path for selector, path in checkpoints.items() if path}
    keywords = {selector: library.policy_keyword(network_name, selector) for selector in given}
    if not given:
        return {}
    # One network serves every selector's specs: building it loads the concepts and an environment.
    network = library.build(network_name, concept_source, invalid_child=invalid_child)
    loop = hierarchy.HierarchicalLoop(network, keep_trace=False)
    return {keywords[selector]: learned.DQNSelectorPolicy(dqn_agent.DQN.from_checkpoint(
        path, hierarchy.SelectorEnvironment(loop, selector))) for selector, path in given.items()}


def add_checkpoint_arguments(parser):
    parser.add_argument('--selector-checkpoint', default=None,
                        help="a train_selector DQN checkpoint for the root (default: the root's rule)")
    parser.add_argument('--grasp-checkpoint', default=None,
                        help="multilevel: a train_selector DQN checkpoint for Grasp (default: its rule)")


def add_regions_argument(parser):
    parser.add_argument('--regions', choices=library.REGIONS, default='deployment',
                        help="validity regions: 'deployment' (Stack may start only within "
                             f"{library.STACK_START_DISTANCE * 100:.0f} cm of the cube, as trained) or "
                             "'training' (each concept's training region)")


def checkpoints_from_arguments(args) -> dict:
    return {library.ROOT: args.selector_checkpoint, library.GRASP: args.grasp_checkpoint}


def policy_summary(args) -> dict:
    """Which policy each of the network's selectors ran (Grasp: multilevel only) and, unless the concepts
    are scripted, the digests of the control concepts' weights, for a launcher's JSON."""
    summary = {'root_policy': args.selector_checkpoint or 'rule'}
    if args.network == 'multilevel':
        summary['grasp_policy'] = args.grasp_checkpoint or 'rule'
    if args.concepts != 'scripted':
        summary['concept_weights'] = learned.weights_digests()
    return summary


def _failure_cause(terminations, selectors) -> str:
    """The last control concept that ended short of success in a failed episode, and how; if none
    failed on its own, the one that the episode's end cut short."""
    failed = [t for t in terminations if t.concept not in selectors and t.reason is not Outcome.SUCCESS]
    if not failed:
        return 'no control concept failed'
    last = ([t for t in failed if not t.episode_end] or failed)[-1]
    return f'{last.concept}: {last.how}'


def _failed_episode(index, summary, terminations, selectors) -> dict:
    """What a failed episode's JSON entry says: where it is in the run, and how each activation ended."""
    return dict(episode=index, outcome=summary.outcome.value, env_steps=summary.env_steps,
                cause=_failure_cause(terminations, selectors),
                ended=[[t.concept, t.how, t.steps] for t in terminations])


def evaluate(network_name, concept_source, episodes, seed, policies=None, invalid_child='mask',
             progress=True, regions='deployment'):
    """`policies`: `library.build` keyword arguments for trained selectors (`selector_policies`)."""
    network = library.build(network_name, concept_source, invalid_child=invalid_child, regions=regions,
                            **(policies or {}))
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    selectors = {s.name for s in network.selectors}
    failures, causes = collections.Counter(), collections.Counter()
    activations, concept_steps = collections.Counter(), collections.Counter()
    successes, failed_episodes = 0, []
    kinematics = classical.shared_kinematics()
    solves_before = kinematics.solves
    start = time.perf_counter()
    for index in tqdm.trange(episodes, desc=f'evaluate {network_name}', disable=not progress):
        summary = loop.run_episode()
        successes += summary.success
        if not summary.success:
            failures[summary.outcome.value] += 1
            # run_episode is one advance, so its terminations are the whole episode's.
            failed_episodes.append(_failed_episode(index, summary, loop.last_terminations, selectors))
            causes[failed_episodes[-1]['cause']] += 1
        activations.update(summary.activations)
        concept_steps.update(summary.concept_steps)
    seconds = time.perf_counter() - start
    return dict(network=network_name, concepts=concept_source, seed=seed, invalid_child=invalid_child,
                regions=regions, episodes=episodes, successes=successes, success_rate=successes / episodes,
                env_steps=loop.env_steps, failures=dict(failures), failure_causes=dict(causes.most_common()),
                failed_episodes=failed_episodes, activations=dict(activations),
                concept_steps=dict(concept_steps), decisions=dict(loop.decisions),
                steps_per_second=loop.env_steps / seconds, wall_seconds=seconds,
                ik_solves_per_episode=(kinematics.solves - solves_before) / episodes)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--network', choices=library.NETWORKS, default='multilevel')
    parser.add_argument('--concepts', choices=library.CONCEPT_SOURCES, default='scripted')
    parser.add_argument('--episodes', type=int, default=100)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--invalid-child', choices=('mask', 'noop'), default='mask')
    add_regions_argument(parser)
    add_checkpoint_arguments(parser)
    parser.add_argument('--json', default=None)
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        parser.error('--episodes must be positive')
    checkpoints = checkpoints_from_arguments(args)
    try:
        policies = selector_policies(checkpoints, args.network, args.concepts, args.invalid_child)
    except (ValueError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    result = evaluate(args.network, args.concepts, args.episodes, args.seed, policies, args.invalid_child,
                      progress=not args.no_progress, regions=args.regions)
    result.update(policy_summary(args))
    print(f'{result["successes"]}/{result["episodes"]} succeeded ({100 * result["success_rate"]:.1f}%), '
          f'{result["env_steps"]} env steps, {result["steps_per_second"]:.0f} steps/s, '
          f'{result["ik_solves_per_episode"]:.1f} IK solves per episode')
    print(f'failures: {result["failures"] or "none"}')
    if result['failure_causes']:
        print(f'failure causes (the last control concept to fail): {result["failure_causes"]}')
        listed = ', '.join(f'{f["episode"]} ({f["cause"]})' for f in result['failed_episodes'])
        print(f'failed episodes (`launch.record` with these flags and `--episode K` records one): {listed}')
    print(f'activations: {result["activations"]}')
    if args.json:
        common.write_json_atomically(args.json, result)
        print(f'wrote {args.json}')
    return result


if __name__ == '__main__':
    main()
