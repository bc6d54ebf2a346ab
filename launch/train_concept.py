"""Trains a control concept (Orient, Lift or Stack) with TRPO in its own task.

  python -m launch.train_concept --concept lift --steps 1000000 --seed 0 --out runs/lift-0

`--concept grasp_and_stack` trains one monolithic TRPO policy on the full task instead: the baseline
that a concept network is compared with.

Rollouts run in `--workers` local processes (one per core by default; the paper used 16). Every
`--eval-every` updates the deterministic policy is evaluated on `--eval-episodes` episodes of a
separately seeded environment and the run is checkpointed (`trpo.npz`, and `best.npz` whenever the
evaluation success rate improves: TRPO with clipped actions can drift after it has learned). A killed run
started again with the same OUT resumes from its last checkpoint (worker episodes restart). Outputs in
OUT: `metrics.csv` (one row per update), `evaluations.csv`, `learning_curve.png`, `result.json`.

`--set KEY=VALUE` (repeatable) changes a field of the task's config, e.g. `--set alpha_h=1.0` for Lift's
linear height shaping, and `--trpo KEY=VALUE` one of TRPO's, e.g. `--trpo initial_log_std=-1.0`;
without them the task and agent are as configured in the code. Both are part of the run's settings.

`--init-from CHECKPOINT` fine-tunes: the run starts from that checkpoint's policy, value function and
observation normalizer (and its TRPO config, `--trpo` changing fields that act after the start), e.g.
the shipped Stack trained further on starts recorded in the network (`--set
"recorded_starts='FILE.npz'"`; string values are quoted Python literals).

`--replay-failed-starts SHARE` begins that share of the training episodes from starts whose episodes
failed (`tasks.shared.start_replay`); evaluations keep the task's own starts. Each worker keeps its own
buffer, emptied when a run resumes.
"""

import argparse
import dataclasses
import functools
import math
import os
import shlex
import sys
import time

import numpy as np
import tqdm

from agents import checkpointing
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from cnrl_suite import learned
from launch import common
import tasks
from tasks.shared import concept as concept_module
from tasks.shared import configs
from tasks.shared import start_replay

# The network's control concepts, and the full task: the monolithic baseline.
TRAINABLE = learned.CONTROL_CONCEPTS + ('grasp_and_stack',)
_EVAL_SEED_OFFSET = 100_000


def evaluate_policy(actor, concept, seed, episodes, overrides=None):
    """(success rate, mean return, outcome counts) of `actor` without exploration."""
    environment = tasks.load(concept, seed=seed, **(overrides or {}))
    successes, returns, outcomes = 0, [], {}
    for _ in range(episodes):
        timestep = environment.reset()
        total = 0.0
        while not timestep.last():
            timestep = environment.step(actor.select_action(timestep.observation))
            total += timestep.reward
        outcome = environment.task.outcome
        outcomes[outcome.value] = outcomes.get(outcome.value, 0) + 1
        successes += outcome is concept_module.Outcome.SUCCESS
        returns.append(total)
    environment.close()
    return successes / episodes, float(np.mean(returns)), outcomes


def training_environment(concept, overrides, replay_share=0.0, seed=None):
    """The task a rollout worker steps: `concept`'s, replaying failed starts for `replay_share` of its
    resets when that is positive."""
    environment = tasks.load(concept, seed=seed, **overrides)
    if replay_share:
        environment.task.replay_failed_starts(start_replay.FailedStartReplay(replay_share))
    return environment


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=TRAINABLE, required=True)
    parser.add_argument('--steps', type=int, required=True, help='environment steps to train for')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', required=True)
    parser.add_argument('--workers', type=int, default=None, help='rollout processes (default: cores)')
    parser.add_argument('--eval-every', type=int, default=25, help='updates between evaluations')
    parser.add_argument('--eval-episodes', type=int, default=20)
    parser.add_argument('--target-success', type=float, default=None,
                        help='stop once an evaluation reaches this success rate')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a field of the task config (repeatable)')
    parser.add_argument('--trpo', action='append', default=[], metavar='KEY=VALUE',
                        help='override a TRPOConfig field (repeatable), e.g. initial_log_std=-1.0')
    parser.add_argument('--init-from', default=None, metavar='CHECKPOINT',
                        help="fine-tune: start from this TRPO checkpoint's policy, value function and "
                             'normalizer (its TRPO config, changed by --trpo); --steps counts new samples')
    parser.add_argument('--replay-failed-starts', type=float, default=0.0, metavar='SHARE',
                        help='share of training resets that replay a failed start (default 0: none)')
    parser.add_argument('--no-progress', action='store_true')
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error('--steps must be positive')
    if not 0.0 <= args.replay_failed_starts < 1.0:
        parser.error(f'--replay-failed-starts must be in [0, 1), got {args.replay_failed_starts}')
    try:
        overrides = common.parse_overrides(args.set)
        tasks.make_config(args.concept, **overrides)
        trpo_overrides = common.parse_overrides(args.trpo)
        config = configs.with_overrides(trpo_config.TRPOConfig, trpo_overrides)
        if args.init_from:
            config = dataclasses.replace(trpo_agent.TRPO.checkpoint_config(args.init_from),
                                         **trpo_overrides)
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    os.makedirs(args.out, exist_ok=True)
    checkpoint = os.path.join(args.out, 'trpo.npz')
    best = os.path.join(args.out, 'best.npz')
    progress_path = os.path.join(args.out, 'progress.json')
    settings = dict(concept=args.concept, seed=args.seed)
    if overrides:  # Absent for the paper's task, so that runs from before --set existed still resume.
        settings['overrides'] = overrides
    if trpo_overrides:
        settings['trpo_overrides'] = trpo_overrides
    if args.init_from:
        settings['init_from'] = args.init_from
    if args.replay_failed_starts:
        settings['replay_failed_starts'] = args.replay_failed_starts
    factory = functools.partial(training_environment, args.concept, overrides, args.replay_failed_starts)
    progress = dict(settings=settings, updates=[], evaluations=[], wall_seconds=0.0, best_success=-1.0)
    try:
        stored = common.load_progress(progress_path, settings, checkpoint)
    except ValueError as e:
        parser.error(str(e))
    if stored is not None:
        agent = trpo_agent.TRPO.from_checkpoint(checkpoint, factory, seed=args.seed, num_workers=args.workers)
        progress = stored
        print(f'resuming from {checkpoint}: {agent.num_steps} steps, {agent.num_updates} updates')
    else:
        agent = trpo_agent.TRPO(factory, config, seed=args.seed, num_workers=args.workers)
        if args.init_from:
            try:
                agent.load_weights(args.init_from)
            except checkpointing.CheckpointError as e:
                agent.close()
                parser.error(str(e))
            print(f'fine-tuning from {args.init_from}')
    progress['eval_episodes'] = args.eval_episodes
    progress.setdefault('commands', []).append(
        ' '.join(['python -m launch.train_concept'] + [shlex.quote(a) for a in argv]))

    def evaluate_and_save():
        rate, mean_return, outcomes = evaluate_policy(
            agent.actor(deterministic=True), args.concept,
            args.seed + _EVAL_SEED_OFFSET + agent.num_updates, args.eval_episodes, overrides)
        progress['evaluations'].append(dict(updates=agent.num_updates, env_steps=agent.num_steps,
                                            success_rate=rate, mean_return=mean_return,
                                            outcomes=str(outcomes)))
        agent.save(checkpoint)
        if rate > progress['best_success']:
            progress['best_success'] = rate
            agent.save(best)
        common.write_json_atomically(progress_path, progress)
        common.write_csv(os.path.join(args.out, 'metrics.csv'), progress['updates'])
        common.write_csv(os.path.join(args.out, 'evaluations.csv'), progress['evaluations'])
        return rate

    start = time.perf_counter()
    timing_before = dict(agent.timing)
    bar = tqdm.tqdm(total=args.steps, initial=min(agent.num_steps, args.steps), unit='step',
                    desc=f'TRPO {args.concept}', disable=args.no_progress)
    try:
        while agent.num_steps < args.steps:
            metrics = agent.update()
            bar.n = min(agent.num_steps, args.steps)
            bar.refresh()
            progress['updates'].append(dict(
                updates=agent.num_updates, env_steps=agent.num_steps,
                mean_episode_return=metrics['mean_episode_return'], episodes=len(metrics['episode_returns']),
                mean_kl=float(metrics['mean_kl']), entropy=float(metrics['entropy']),
                value_loss=float(metrics['value_loss'])))
            if not math.isnan(metrics['mean_episode_return']):
                bar.set_postfix(ret=f'{metrics["mean_episode_return"]:.1f}')
            if agent.num_updates % args.eval_every == 0:
                rate = evaluate_and_save()
                bar.set_postfix(ret=f'{metrics["mean_episode_return"]:.1f}', success=f'{rate:.2f}')
                if args.target_success is not None and rate >= args.target_success:
                    break
        bar.close()
        if not progress['evaluations'] or progress['evaluations'][-1]['updates'] != agent.num_updates:
            evaluate_and_save()
    finally:
        progress['wall_seconds'] += time.perf_counter() - start
        timing = {k: agent.timing[k] - timing_before.get(k, 0.0) for k in agent.timing}
        agent.close()
    common.write_json_atomically(progress_path, progress)
    wall = max(time.perf_counter() - start, 1e-9)
    agent_seconds = timing['learner_seconds'] + timing['actor_seconds']
    evaluations = progress['evaluations']
    result = dict(**settings, commands=progress['commands'], env_steps=agent.num_steps, updates=agent.num_updates,
                  final_success_rate=evaluations[-1]['success_rate'], best_success_rate=progress['best_success'],
                  agent_seconds=agent_seconds, environment_seconds=timing['environment_seconds'],
                  agent_share_of_wall_time=agent_seconds / wall, trpo_config=dataclasses.asdict(config))
    common.write_json_atomically(os.path.join(args.out, 'result.json'), result)
    updates = progress['updates']
    common.plot_curve(os.path.join(args.out, 'learning_curve.png'), [u['env_steps'] for u in updates],
                      {'mean training episode return': [u['mean_episode_return'] for u in updates]},
                      'environment steps', f'TRPO {args.concept}, seed {args.seed}')
    print(f'{args.concept}: {agent.num_steps} steps, final success {result["final_success_rate"]:.2f}, '
          f'best {result["best_success_rate"]:.2f}')
    print(f'agent share of wall time: {100 * result["agent_share_of_wall_time"]:.1f}% (learner '
          f'{timing["learner_seconds"]:.1f} s, acting {timing["actor_seconds"]:.1f} s, environment '
          f'{timing["environment_seconds"]:.1f} s)')
    print(f'outputs: {args.out}/ (trpo.npz, best.npz, metrics.csv, evaluations.csv, learning_curve.png, '
          f'result.json)')
    return result


if __name__ == '__main__':
    main()
