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
reached 95% at its first or second evaluation in 10 seeds of 10, 7 at the first (docs/results.md). `--dqn
FIELD=VALUE` is part of the run's settings.
"""

import argparse

from agents import checkpointing
from agents.dqn import config as dqn_config
from cnrl_suite import library
from cnrl_suite import training
from cnrl_suite.training import runs
from cnrl_suite.training import selector as selector_training
from launch import common
from tasks.shared import configs


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_network_arguments(parser)
    parser.add_argument('--max-env-steps', type=common.count, default=runs.SELECTOR_BUDGET)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--json', default=None, type=common.output_file, help='results JSON (default OUT/result.json)')
    parser.add_argument('--eval-every', type=common.count, default=selector_training.EVAL_EVERY_EPISODES,
                        help='training episodes')
    parser.add_argument('--eval-episodes', type=common.count, default=selector_training.EVAL_EPISODES)
    parser.add_argument('--invalid-child', choices=('mask', 'noop'), default='noop',
                        help="in training, let children outside their validity region be chosen and "
                             "answer with one no-op step (the paper's variant, the default), or mask "
                             'them out of the choice')
    parser.add_argument('--invalid-choice-penalty', type=float,
                        default=selector_training.INVALID_CHOICE_PENALTY,
                        help="no-op variant: the reward a choice outside the child's region costs, as a "
                             "share of the selector's best step reward (0 is the paper's: only the "
                             "wasted step's discount)")
    parser.add_argument('--eval-invalid-child', choices=('mask', 'noop'), default='noop',
                        help='how evaluation episodes treat children outside their validity region: '
                             "as in training, the paper's no-op (the default: with masks most choices "
                             'are forced and an untrained selector already succeeds), or masked out, as '
                             'a deployed network does')
    common.add_regions_argument(parser)
    parser.add_argument('--recovery', action='store_true',
                        help='add Release and Restack to the root (cnrl_suite.recovery): the trained root '
                             'has two more actions')
    parser.add_argument('--stop-at-target', action='store_true',
                        help='stop at the first evaluation that reaches 95%% success')
    parser.add_argument('--selector', default=library.ROOT,
                        help=f'the selector to train (default the root, {library.ROOT}; in the '
                             f'multilevel network also {library.GRASP}); the others act by their rules '
                             'or checkpoints')
    parser.add_argument('--grasp-checkpoint', default=None, type=common.existing_file,
                        help='multilevel, training the root: a trained Grasp selector (train_selector '
                             '--selector grasp), frozen, as the paper trained each selector after its '
                             'children')
    parser.add_argument('--dqn', action='append', default=[], metavar='KEY=VALUE',
                        help='override a DQNConfig field (repeatable), e.g. learning_starts=200')
    parser.add_argument('--no-progress', action='store_true')
    return parser


def _print_result(result, json_path: str, out: str) -> None:
    print(f'env_steps_to_95={result.env_steps_to_95} decisions_to_95={result.decisions_to_95} '
          f'final_success_rate={result.final_success_rate:.2f} env_steps={result.env_steps} '
          f'decisions={result.decisions} eval_env_steps={result.eval_env_steps}')
    print(f'agent share of wall time: {100 * result.agent_share_of_wall_time:.1f}% '
          f'(DQN acting and learning against the hierarchical loop and physics)')
    print('wall time: ' + ', '.join(f'{name} {100 * share:.1f}%' for name, share in result.time_split.items())
          + ' (loop: the hierarchical loop\'s own Python)')
    print(f'outputs: {json_path}, {out}/metrics.csv, {out}/learning_curve.png, {result.checkpoint}')


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        dqn = configs.with_overrides(dqn_config.DQNConfig, common.parse_overrides(args.dqn, '--dqn'))
        config = training.SelectorTrainingConfig(
            network=args.network, concepts=args.concepts, selector=args.selector,
            max_env_steps=args.max_env_steps, invalid_child=args.invalid_child,
            invalid_choice_penalty=args.invalid_choice_penalty, eval_invalid_child=args.eval_invalid_child,
            regions=args.regions, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
            stop_at_target=args.stop_at_target, grasp_checkpoint=args.grasp_checkpoint,
            recovery=args.recovery)
        result = training.train_selector(config, dqn, args.out, args.seed, result_path=args.json,
                                         progress_bar=not args.no_progress)
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    _print_result(result, args.json or f'{args.out}/result.json', args.out)
    return result.to_dict()


if __name__ == '__main__':
    main()
