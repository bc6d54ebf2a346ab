"""What the launchers' command lines share: override flags, network flags and JSON output."""

import argparse
import ast

from agents import checkpointing
from cnrl_suite import evaluation
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite.training import runs

write_json = runs.write_json_atomically


def parse_overrides(pairs, flag: str = '--set') -> dict:
    """`['alpha_h=1.0', 'cylinder_radius=0.03']` as config overrides; values are Python literals."""
    overrides = {}
    for pair in pairs or ():
        key, sep, text = pair.partition('=')
        if not sep or not key:
            raise argparse.ArgumentTypeError(f'{flag} takes KEY=VALUE, got {pair!r}')
        try:
            overrides[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError) as e:
            raise argparse.ArgumentTypeError(f'{flag} {key}: {text!r} is not a Python literal') from e
    return overrides


def add_network_arguments(parser, concepts_default: str = 'scripted') -> None:
    parser.add_argument('--network', choices=library.NETWORKS, default='multilevel')
    parser.add_argument('--concepts', choices=library.CONCEPT_SOURCES, default=concepts_default)


def add_regions_argument(parser) -> None:
    parser.add_argument('--regions', choices=library.REGIONS, default='deployment',
                        help="validity regions: 'deployment' (Stack may start only within "
                             f"{library.STACK_START_DISTANCE * 100:.0f} cm of the cube, as trained) or "
                             "'training' (each concept's training region)")


def add_checkpoint_arguments(parser) -> None:
    parser.add_argument('--selector-checkpoint', default=None,
                        help="a train_selector DQN checkpoint for the root (default: the root's rule)")
    parser.add_argument('--grasp-checkpoint', default=None,
                        help="multilevel: a train_selector DQN checkpoint for Grasp (default: its rule)")


def checkpoints_from_arguments(args) -> dict:
    return {library.ROOT: args.selector_checkpoint, library.GRASP: args.grasp_checkpoint}


def add_deployed_network_arguments(parser, concepts_default: str = 'scripted') -> None:
    """The network a launcher runs: `--network`, `--concepts`, `--invalid-child`, `--regions` and the
    selectors' checkpoints (`network_from_arguments` builds it)."""
    add_network_arguments(parser, concepts_default)
    parser.add_argument('--invalid-child', choices=('mask', 'noop'), default='mask')
    add_regions_argument(parser)
    add_checkpoint_arguments(parser)


def network_from_arguments(parser, args):
    """The network `add_deployed_network_arguments`' flags name, its selectors trained where a checkpoint
    is given; a bad checkpoint ends the launcher with its error."""
    try:
        policies = learned.dqn_selector_policies(checkpoints_from_arguments(args), args.network,
                                                 args.concepts, args.invalid_child)
    except (ValueError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    return library.build(args.network, args.concepts, invalid_child=args.invalid_child, regions=args.regions,
                         **policies)


def policy_summary(args) -> dict:
    """`evaluation.policy_summary` of the network flags, for a launcher's JSON."""
    return evaluation.policy_summary(args.network, args.concepts, checkpoints_from_arguments(args))
