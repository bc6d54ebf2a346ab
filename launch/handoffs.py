"""Where a control concept starts in a concept network, against where its own task starts it.

  python -m launch.handoffs --concept stack --network multilevel --concepts learned \
      --episodes 300 --seed 2000 [--task-episodes 200] [--set KEY=VALUE ...] [--json PATH] \
      [--save-starts FILE.npz] [--selector-checkpoint DQN.npz] [--grasp-checkpoint DQN.npz]

A concept trained in its own task only works in a network if the task's starts cover the states the
network hands it. This runs the network's episodes and records the world at every activation of
`--concept`, with how that activation ended, and resets the concept's task (its config changed by
`--set`) `--task-episodes` times. It prints percentiles of each start measure for the task's starts
and for the network's, split by whether the activation succeeded, and for the failed ones also at
their end. The measures: the arm's joint speed, the hand's tilt from pointing down, the prism's centre
in the pinch frame and its turn about the finger line, and the concept's own errors where its
definition has them (Orient's and Stack's distance, theta_xy and theta_z).

`--save-starts` also writes the full physics state at every activation's start, which a task replays
as its starts (Lift's and Stack's `--set "recorded_starts='FILE'"`): the concept then trains on the states the network
really hands it. `--selector-checkpoint` and `--grasp-checkpoint` run the network with trained
selectors, as `launch.evaluate` does, since a trained root hands over in other states than its rule.
"""

import argparse
import collections
import os
import shlex
import sys

import numpy as np

from agents import checkpointing
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from launch import common
from launch import evaluate
import tasks
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import recorded_starts
from tasks.shared.concept import Outcome

PERCENTILES = (0, 5, 25, 50, 75, 95, 100)


def start_measures(world, definition) -> dict:
    """The measures of one start state, each a float."""
    pinch = world.pinch_xmat.reshape(3, 3)
    prism_in_pinch = pinch.T @ (world.prism_pos - world.pinch_pos)
    prism_axes_in_pinch = pinch.T @ world.prism_xmat.reshape(3, 3)
    face = prism_axes_in_pinch[:, 2] * (np.sign(prism_axes_in_pinch[2, 2]) or 1.)  # The face nearest z.
    measures = {
        'arm_speed': float(np.linalg.norm(world.joint_vel[:constants.NUM_ARM_JOINTS])),
        'hand_tilt_deg': geometry.tilt_degrees(world.pinch_xmat),  # Pinch z points down.
        'prism_in_pinch_x': float(prism_in_pinch[0]),
        'prism_in_pinch_y': float(prism_in_pinch[1]),
        'prism_in_pinch_z': float(prism_in_pinch[2]),
        'prism_pivot_deg': float(np.degrees(np.arctan2(face[1], face[2]))),
    }
    if hasattr(definition, 'errors'):
        distance, theta_xy, theta_z = definition.errors(world)
        measures.update(error_distance=float(distance), error_theta_xy=float(theta_xy),
                        error_theta_z=float(theta_z))
    return measures


class _ActivationRecorder:
    """A loop logger that keeps the measures at the start and end of every activation of one concept,
    and how it ended."""

    def __init__(self, loop, concept_name, definition):
        self._loop, self._name, self._definition = loop, concept_name, definition
        self._open = None
        self.activations = []  # (start measures, end measures, outcome value).
        self.physics_states = []  # (qpos, qvel, act) at each activation's start.

    def write(self, event):
        if event['kind'] == 'decision' and event['decision'].choice == self._name:
            self._open = start_measures(self._loop.world, self._definition)
            self.physics_states.append(recorded_starts.physics_state(self._loop.environment.physics))
        elif event['kind'] == 'step' and self._open is not None:
            for termination in event['record'].terminations:
                if termination.concept == self._name:
                    end = start_measures(self._loop.world, self._definition)
                    self.activations.append((self._open, end, termination.reason.value))
                    self._open = None


def network_starts(concept_name, network_name, concept_source, episodes, seed, policies=None):
    """`policies`: trained selectors as `launch.evaluate.selector_policies` gives them (default: rules)."""
    network = library.build(network_name, concept_source, **(policies or {}))
    if concept_name not in network.nodes or network[concept_name].is_selector:
        controls = sorted(n for n in network.nodes if not network[n].is_selector)
        raise ValueError(f'{concept_name!r} is not a control concept of the {network_name} network '
                         f'(it has {controls})')
    definition = network[concept_name].definition
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    recorder = _ActivationRecorder(loop, concept_name, definition)
    loop.logger = recorder
    successes = sum(loop.run_episode().success for _ in range(episodes))
    return recorder, successes


def task_starts(concept_name, episodes, seed, overrides=None):
    env = tasks.load(concept_name, seed=seed, **(overrides or {}))
    definition = env.task.definition
    starts = []
    for _ in range(episodes):
        env.reset()
        starts.append(start_measures(env.task.world_state, definition))
    return starts


def percentiles(rows) -> dict:
    if not rows:
        return {}
    return {key: np.percentile([r[key] for r in rows], PERCENTILES).round(4).tolist() for key in rows[0]}


def _print_table(title, table, count):
    print(f'{title} ({count} starts): percentiles {list(PERCENTILES)}')
    for key, values in table.items():
        print(f'  {key:18s}' + ''.join(f'{v:9.3f}' for v in values))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', choices=learned.CONTROL_CONCEPTS, required=True)
    parser.add_argument('--network', choices=library.NETWORKS, default='multilevel')
    parser.add_argument('--concepts', choices=library.CONCEPT_SOURCES, default='learned')
    parser.add_argument('--episodes', type=int, default=300, help='network episodes')
    parser.add_argument('--task-episodes', type=int, default=200, help="resets of the concept's task")
    parser.add_argument('--seed', type=int, default=2000)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help="override a field of the concept's task config (repeatable)")
    evaluate.add_checkpoint_arguments(parser)
    parser.add_argument('--json', default=None)
    parser.add_argument('--save-starts', default=None, metavar='FILE.npz',
                        help="write the physics state at each of the network's activations of --concept")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.episodes <= 0 or args.task_episodes <= 0:
        parser.error('--episodes and --task-episodes must be positive')
    try:
        overrides = common.parse_overrides(args.set)
        tasks.make_config(args.concept, **overrides)
        policies = evaluate.selector_policies(evaluate.checkpoints_from_arguments(args), args.network,
                                              args.concepts, 'mask')
    except (argparse.ArgumentTypeError, ValueError, TypeError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    recorder, successes = network_starts(args.concept, args.network, args.concepts, args.episodes,
                                         args.seed, policies)
    in_network = recorder.activations
    in_task = task_starts(args.concept, args.task_episodes, args.seed, overrides)
    endings = collections.Counter(outcome for _, _, outcome in in_network)
    succeeded = [start for start, _, outcome in in_network if outcome == Outcome.SUCCESS.value]
    failed = [(start, end) for start, end, outcome in in_network if outcome != Outcome.SUCCESS.value]
    result = dict(concept=args.concept, network=args.network, concepts=args.concepts,
                  **evaluate.policy_summary(args),
                  episodes=args.episodes, seed=args.seed, task_overrides=overrides, network_successes=successes,
                  activations=len(in_network), activation_endings=dict(endings.most_common()),
                  percentiles=list(PERCENTILES), task=percentiles(in_task),
                  network_succeeded=percentiles(succeeded),
                  network_failed=percentiles([start for start, _ in failed]),
                  network_failed_at_end=percentiles([end for _, end in failed]))
    print(f'{args.network} network over {args.concepts} concepts: {successes}/{args.episodes} episodes '
          f'succeeded; {len(in_network)} {args.concept} activations ended {dict(endings.most_common())}')
    _print_table(f'{args.concept} task', result['task'], len(in_task))
    _print_table('network, activation succeeded', result['network_succeeded'], len(succeeded))
    _print_table('network, activation failed', result['network_failed'], len(failed))
    _print_table('network, activation failed, at its end', result['network_failed_at_end'], len(failed))
    if args.json:
        common.write_json_atomically(args.json, result)
        print(f'wrote {args.json}')
    if args.save_starts:
        if not recorder.physics_states:
            parser.error(f'{args.concept} never started in {args.episodes} episodes: no start states to save')
        command = ' '.join(['python -m launch.handoffs'] + [shlex.quote(a) for a in argv])
        arrays = recorded_starts.to_arrays(recorder.physics_states, command, result.get('concept_weights'))
        os.makedirs(os.path.dirname(os.path.abspath(args.save_starts)), exist_ok=True)
        checkpointing.write_atomically(args.save_starts, lambda f: np.savez(f, **arrays))
        print(f'wrote {len(recorder.physics_states)} {args.concept} start states to {args.save_starts}')
    return result


if __name__ == '__main__':
    main()
