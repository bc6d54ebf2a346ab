"""Reference figures for each task: its specs and fixed policies' success rates, or another library's agent.

  python -m launch.baselines [--episodes 100] [--seed 0] [--json PATH]
  python -m launch.baselines --agent {ppo,sac,trpo} --task {orient,lift,stack} --steps N --seed S --out DIR
  python -m launch.baselines --agent {dqn,maskable_ppo} --selector root --steps 22000 --seed S --out DIR

For each task it prints the observation's keys with their shapes and the action's shape and bounds,
then a table of success rates over `--episodes` episodes at `--seed`: uniform random actions, the
IK-scripted controllers and the shipped learned policies, each in the concept's own task (the shipped
Stack on the task's own starts, not the recorded hand-offs it trained on half the time); for
`grasp_and_stack` the scripted and learned concepts run in the two-level network with its fixed rules
(`cnrl_suite.baselines`).

With `--agent` it trains a Stable-Baselines3 (or sb3-contrib) agent with its library's defaults instead
(`cnrl_suite.sb3_baselines`; `pip install -e '.[baselines]'`): PPO, SAC or TRPO in a control concept's
task, or DQN (the paper's no-op variant) or MaskablePPO (masks) as the two-level network's root or Grasp
selector over the shipped concepts. Before training and every `--eval-every` environment steps its
deterministic policy is evaluated on `--eval-episodes` episodes as ours are (a selector in the variant it
trains in, or `--eval-invalid-child`) and the run is checkpointed; OUT gets `checkpoint.npz` (the
model, replay buffer and progress in one atomic file), `model.zip`,
`progress.json`, `evaluations.csv`, `learning_curve.png` and `result.json` (`env_steps_to_95`), and
a killed run started again with the same OUT resumes from its last checkpoint. `launch.sweep ... --
baselines --agent A ...` runs it over seeds.
"""

import argparse
import sys

from cnrl_suite import baselines
from cnrl_suite import library
from cnrl_suite import sb3_baselines
from launch import common
import tasks

_SELECTORS = {'root': library.ROOT, 'grasp': library.GRASP}


def _specs(name: str) -> dict:
    environment = tasks.load(name, seed=0)
    action = environment.action_spec()
    specs = dict(observation={key: list(spec.shape) for key, spec in environment.observation_spec().items()},
                 action=dict(shape=list(action.shape), minimum=action.minimum.round(3).tolist(),
                             maximum=action.maximum.round(3).tolist()))
    environment.close()
    return specs


def _train(parser, args, argv):
    """Trains the `--agent` baseline and prints what it reached."""
    if (args.task is None) == (args.selector is None) or args.steps is None or args.out is None:
        parser.error('--agent needs --steps, --out and one of --task (ppo, sac, trpo) or --selector (dqn, '
                     'maskable_ppo)')
    try:
        config = sb3_baselines.BaselineConfig(args.agent, args.task or _SELECTORS[args.selector], args.steps,
                                              args.eval_every, args.eval_episodes, args.eval_invalid_child)
        command = common.command_line('baselines', argv)
        result = sb3_baselines.train_baseline(config, args.out, args.seed, command, progress_bar=not args.no_progress)
    except ValueError as e:
        parser.error(str(e))
    first = result['env_steps_to_95']
    print(f'{args.agent} on {config.target}: {result["env_steps"]} steps, final success '
          f'{result["final_success_rate"]:.2f}, best {result["best_success_rate"]:.2f}, first 95% at '
          f'{"never" if first is None else f"{first:,}"}; {result["wall_seconds"]:.0f} s')
    print(f'outputs: {args.out}/ (checkpoint.npz, model.zip, progress.json, evaluations.csv, '
          'learning_curve.png, result.json)')
    return result


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--episodes', type=common.count, default=100)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--json', default=None, type=common.output_file)
    parser.add_argument('--agent', choices=sb3_baselines.CONTROL_AGENTS + sb3_baselines.SELECTOR_AGENTS)
    parser.add_argument('--task', choices=sb3_baselines.CONTROL_TASKS)
    parser.add_argument('--selector', choices=tuple(_SELECTORS))
    parser.add_argument('--steps', type=common.count, help='environment steps to train for')
    parser.add_argument('--out', type=common.output_folder)
    parser.add_argument('--eval-every', type=common.count, default=25_600, help='environment steps between evaluations')
    parser.add_argument('--eval-episodes', type=common.count, default=20)
    parser.add_argument('--no-progress', action='store_true')
    parser.add_argument('--eval-invalid-child', choices=('noop', 'mask'), default=None,
                        help="a selector's evaluation variant (default: the one it trains in, DQN's noop, "
                             "MaskablePPO's mask)")
    args = parser.parse_args(argv)
    if args.agent:
        return _train(parser, args, argv)
    specs = {name: _specs(name) for name in tasks.TASKS}
    for name, spec in specs.items():
        observation = ', '.join(f'{key} {tuple(shape)}' for key, shape in spec['observation'].items())
        print(f'{name}: observation {observation}; action {tuple(spec["action"]["shape"])} in '
              f'[{spec["action"]["minimum"]}, {spec["action"]["maximum"]}]')
    rates = baselines.success_table(args.episodes, args.seed)
    print(f'\n| task | {" | ".join(baselines.POLICIES)} |\n|---|{"---|" * len(baselines.POLICIES)}')
    for name, row in rates.items():
        print(f'| `{name}` | ' + ' | '.join(f'{100 * row[p]:.0f}%' for p in baselines.POLICIES) + ' |')
    print(f'({args.episodes} episodes each at --seed {args.seed})')
    if args.json:
        common.write_json(args.json, dict(episodes=args.episodes, seed=args.seed, specs=specs,
                                          success_rates=rates))
    return rates


if __name__ == '__main__':
    main()
