"""Trains a control concept (Orient, Lift or Stack) with TRPO in its own task.

  python -m launch.train_concept --concept lift --steps 1000000 --seed 0 --out runs/lift-0

`--concept grasp_and_stack` trains one monolithic TRPO policy on the full task instead: the baseline
that a concept network is compared with.

Rollouts run in `--workers` local processes (one per core by default; the paper used 16), or with
`--backend ray` in as many Ray actors on the cluster at `--ray-address` (default: a running local Ray
instance, else a new one; `auto`; `HOST:PORT`). Both give the same batches, so a run may resume on the
other backend; a Ray worker that dies is replaced with new seeds and the run goes on. Every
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

`--network-handoffs SHARE` begins that share of the episodes, training and evaluation, where the
two-level network over learned concepts (fixed rules, masks) starts the concept, run afresh at each
reset (`cnrl_suite.handoff_starts`): the concept trains inside the network with every other concept
frozen, those of `--handoff-weights DIR` (default the shipped weights; `launch.ship_weights --dest DIR`
fills one), e.g. `--concept stack --init-from assets/weights/stack.npz --network-handoffs 1.0`;
`--handoff-concepts mixed` takes the scripted Orient, Lift or Stack where DIR has no weights.
`--successor-bonus B` adds B to the reward of a successful end from which that network, run on,
completes the full task within its step limit (`cnrl_suite.successor_bonus`).
"""

import argparse
import dataclasses
import sys

from agents import checkpointing
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from cnrl_suite import library
from cnrl_suite import training
from cnrl_suite.training import concept as concept_training
from launch import common
from tasks.shared import configs


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=concept_training.TRAINABLE, required=True)
    parser.add_argument('--steps', type=common.count, required=True, help='environment steps to train for')
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--workers', type=common.non_negative, default=None, help='rollout workers (default: cores)')
    common.add_backend_arguments(parser)
    parser.add_argument('--eval-every', type=common.count, default=25, help='updates between evaluations')
    parser.add_argument('--eval-episodes', type=common.count, default=20)
    parser.add_argument('--target-success', type=float, default=None,
                        help='stop once an evaluation reaches this success rate')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a field of the task config (repeatable)')
    parser.add_argument('--trpo', action='append', default=[], metavar='KEY=VALUE',
                        help='override a TRPOConfig field (repeatable), e.g. initial_log_std=-1.0')
    parser.add_argument('--init-from', default=None, type=common.existing_file, metavar='CHECKPOINT',
                        help="fine-tune: start from this TRPO checkpoint's policy, value function and "
                             'normalizer (its TRPO config, changed by --trpo); --steps counts new samples')
    parser.add_argument('--replay-failed-starts', type=float, default=0.0, metavar='SHARE',
                        help='share of training resets that replay a failed start (default 0: none)')
    parser.add_argument('--network-handoffs', type=float, default=0.0, metavar='SHARE',
                        help="share of resets that start where the network starts the concept (default 0)")
    parser.add_argument('--handoff-weights', default=None, type=common.existing_folder, metavar='DIR',
                        help='the learned concepts of that network (default: the shipped weights)')
    parser.add_argument('--handoff-concepts', default='learned', choices=library.CONCEPT_SOURCES,
                        help="where that network's Orient, Lift and Stack come from (default: learned)")
    parser.add_argument('--successor-bonus', type=float, default=0.0, metavar='B',
                        help='reward at a success from which that network completes the task (default 0)')
    parser.add_argument('--no-progress', action='store_true')
    return parser


def _configs(args):
    """The run's config and TRPO's, from the flags."""
    config = training.ConceptTrainingConfig(
        concept=args.concept, steps=args.steps, task_overrides=common.parse_overrides(args.set),
        workers=args.workers, backend=args.backend, ray_address=args.ray_address, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
        target_success=args.target_success, init_from=args.init_from,
        replay_failed_starts=args.replay_failed_starts, network_handoffs=args.network_handoffs,
        handoff_weights=args.handoff_weights, handoff_concepts=args.handoff_concepts,
        successor_bonus=args.successor_bonus)
    trpo_overrides = common.parse_overrides(args.trpo, '--trpo')
    if args.init_from:
        return config, dataclasses.replace(trpo_agent.TRPO.checkpoint_config(args.init_from), **trpo_overrides)
    return config, configs.with_overrides(trpo_config.TRPOConfig, trpo_overrides)


def _print_result(result, out: str) -> None:
    print(f'{result.settings["concept"]}: {result.env_steps} steps, final success '
          f'{result.final_success_rate:.2f}, best {result.best_success_rate:.2f}')
    print(f'agent share of wall time: {100 * result.agent_share_of_wall_time:.1f}% (learner '
          f'{result.learner_seconds:.1f} s, acting {result.actor_seconds:.1f} s, environment '
          f'{result.environment_seconds:.1f} s)')
    print(f'outputs: {out}/ (trpo.npz, best.npz, metrics.csv, evaluations.csv, learning_curve.png, '
          f'result.json)')


def main(argv=None):
    parser = _parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    command = common.command_line('train_concept', argv)
    try:
        config, trpo = _configs(args)
        result = training.train_concept(config, trpo, args.out, args.seed, progress_bar=not args.no_progress,
                                        command=command)
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    _print_result(result, args.out)
    return result.to_dict()


if __name__ == '__main__':
    main()
