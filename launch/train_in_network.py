"""Fine-tunes each concept in turn inside the network, keeping it only where the network does better.

  python -m launch.train_in_network --out runs/in-network [--concepts stack,lift,orient] [--rounds 2] \
      [--steps 300000] [--network-episodes 1000] [--network-seed 3000] [--successor-bonus B] [--seed 0] \
      [--handoff-concepts scripted] [--set lift.long_axis_range=0.04]

Each step trains one concept with TRPO from its current weights on the two-level network's live
hand-offs (`train_concept --network-handoffs`: every other concept frozen), ships it into a candidate
copy of the weights and evaluates the network (fixed rules, masks) on `--network-episodes` episodes at
`--network-seed`; the candidate is kept only if it succeeds in more. A round that keeps no concept ends
the run. `--handoff-concepts scripted` has the scripted network hand over in training instead. With
`--successor-bonus B` a concept's successful end earns B more where the network, run on from it,
completes the full task (`cnrl_suite.successor_bonus`). `--set CONCEPT.FIELD=VALUE` (repeatable) changes a
field of that concept's task config for its steps, over those it was trained with, and it ships with the
change (a reward term, e.g. Lift's `long_axis_range`). OUT gets `weights/` (the kept
weights: `CNRL_WEIGHTS_DIR=OUT/weights` runs any launcher on them), `runs/`, `candidates/` and
`in_network.json` (every step's network evaluation and whether it was kept); started again with the
same OUT, a run skips its finished steps and resumes the running one (`cnrl_suite.training.in_network`).
"""

import argparse
import json
import sys

from cnrl_suite import library
from cnrl_suite.training import in_network
from launch import common


def _concepts(text: str):
    return tuple(name.strip() for name in text.split(',') if name.strip())


def _task_changes(pairs) -> dict:
    """`['lift.long_axis_range=0.04']` as {'lift': {'long_axis_range': 0.04}}."""
    changes = {}
    for key, value in common.parse_overrides(pairs).items():
        concept, sep, field = key.partition('.')
        if not sep or not concept or not field:
            raise argparse.ArgumentTypeError(f'--set takes CONCEPT.FIELD=VALUE, got {key!r}')
        changes.setdefault(concept, {})[field] = value
    return changes


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = in_network.InNetworkConfig()
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--concepts', type=_concepts, default=defaults.concepts, help="e.g. 'stack,lift,orient'")
    parser.add_argument('--rounds', type=common.count, default=defaults.rounds)
    parser.add_argument('--steps', type=common.count, default=defaults.steps, help='TRPO samples per step')
    parser.add_argument('--handoff-share', type=float, default=defaults.handoff_share)
    parser.add_argument('--handoff-concepts', default=defaults.handoff_concepts, choices=library.CONCEPT_SOURCES,
                        help="the concepts of the network that hands over in training (default 'learned')")
    parser.add_argument('--eval-every', type=common.count, default=defaults.eval_every)
    parser.add_argument('--eval-episodes', type=common.count, default=defaults.eval_episodes)
    parser.add_argument('--network-episodes', type=common.count, default=defaults.network_episodes)
    parser.add_argument('--network-seed', type=common.seed, default=defaults.network_seed)
    parser.add_argument('--ship-episodes', type=common.count, default=defaults.ship_episodes)
    parser.add_argument('--start-weights', type=common.existing_folder, default=defaults.start_weights)
    parser.add_argument('--successor-bonus', type=float, default=defaults.successor_bonus,
                        help='reward at a success from which the network completes the task (default 0)')
    parser.add_argument('--set', action='append', default=[], metavar='CONCEPT.FIELD=VALUE',
                        help="a change to a concept's task config for its steps, e.g. lift.long_axis_range=0.04")
    parser.add_argument('--workers', type=common.non_negative, default=None, help='rollout workers (default: cores)')
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        task_changes = _task_changes(args.set)
    except argparse.ArgumentTypeError as e:
        parser.error(str(e))
    try:
        config = in_network.InNetworkConfig(
            concepts=args.concepts, rounds=args.rounds, steps=args.steps, handoff_share=args.handoff_share,
            handoff_concepts=args.handoff_concepts, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
            network_episodes=args.network_episodes, network_seed=args.network_seed, ship_episodes=args.ship_episodes,
            start_weights=args.start_weights, workers=args.workers, successor_bonus=args.successor_bonus,
            task_changes=task_changes)
        state = in_network.InNetworkTraining(args.out, config, args.seed).run(progress_bar=not args.no_progress)
    except ValueError as e:
        parser.error(str(e))
    print(f"start: {state['start']['network']['successes']}/{args.network_episodes} at --seed {args.network_seed}")
    for step in state['steps']:
        print(f"round {step['round']} {step['concept']}: {step['network']['successes']}/{args.network_episodes}"
              f"{' (kept)' if step['kept'] else ''}; failures {json.dumps(step['network']['failures_by_concept'])}")
    print(f'weights kept: {args.out}/weights; steps in {args.out}/{in_network.STATE_FILE}')
    return state


if __name__ == '__main__':
    main()
