"""What the launchers' command lines share: checked argument types, override flags, network flags and
JSON output.

The argument types check a flag's value when the command line is parsed, before any work starts: a
bad value ends the launcher with an argparse error (exit status 2) naming the flag, with no traceback
and nothing written.
"""

import argparse
import ast
import os
import shlex
import tempfile

from agents import checkpointing
from agents import ray_runtime
from cnrl_suite import evaluation
from cnrl_suite import finger_tuck
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import takeover
from cnrl_suite.training import runs
from tasks.shared import configs

write_json = runs.write_json_atomically


def count(text: str) -> int:
    """An integer >= 1 (episodes, steps, rounds)."""
    return _integer(text, 1)


def non_negative(text: str) -> int:
    """An integer >= 0 (an episode index, a worker count where 0 means in-process)."""
    return _integer(text, 0)


def _integer(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if value < low:
        raise argparse.ArgumentTypeError(f'must be {low} or more, got {value}')
    return value


def seed(text: str) -> int:
    """A seed: an integer in [0, 2**32)."""
    try:
        return configs.check_seed(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f'a seed is an integer in [0, 2**32), got {text!r}') from None


def existing_file(text: str) -> str:
    """A path to a file that exists (a checkpoint, recorded starts)."""
    if not os.path.isfile(text):
        raise argparse.ArgumentTypeError(f'{text!r} is a folder, not a file' if os.path.isdir(text)
                                         else f'no file {text!r}')
    return text


def existing_folder(text: str) -> str:
    """A path to a folder that exists (a training run's)."""
    if not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f'{text!r} is a file, not a folder' if os.path.exists(text)
                                         else f'no folder {text!r}')
    return text


def output_folder(text: str) -> str:
    """A folder to write into: an existing writable folder, or one that can be created there."""
    if os.path.exists(text) and not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f'{text!r} is a file, not a folder')
    _check_writable(text if os.path.isdir(text) else _existing_parent(text), text)
    return text


def output_file(text: str) -> str:
    """A file to write: not a folder, in a folder that exists or can be created, writable."""
    if os.path.isdir(text):
        raise argparse.ArgumentTypeError(f'{text!r} is a folder, not a file')
    _check_writable(_existing_parent(os.path.dirname(os.path.abspath(text))), text)
    return text


def _existing_parent(path: str) -> str:
    path = os.path.abspath(path)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    return path


def _check_writable(folder: str, text: str) -> None:
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f'cannot create {text!r}: {folder!r} is a file')
    try:  # Writing tells what permission bits do not (a read-only file system, /proc, root's access).
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f'cannot write {text!r}: {folder!r} is not writable ({e.strerror})'
                                         ) from None


def command_line(launcher: str, argv) -> str:
    """How a run was started, as a shell command: `python -m launch.LAUNCHER` and its quoted flags."""
    return ' '.join([f'python -m launch.{launcher}'] + [shlex.quote(a) for a in argv])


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


def add_grip_argument(parser) -> None:
    parser.add_argument('--grip', choices=library.GRIPS, default='moderate',
                        help="how Staging-2 and Stack hold the prism: 'moderate', the grip Stack is trained "
                             "with (default), or 'firm', at the fingers' torque cap")


def add_finger_2_argument(parser) -> None:
    parser.add_argument('--finger-2', choices=library.FINGER_2_POSITIONS, default='open',
                        help="where finger 2, which no concept commands, is while Staging-1, Orient and Lift "
                             "bring the hand to the prism: 'open', as they were trained (default), or "
                             "'tucked' half way in where the cube stands within "
                             f"{finger_tuck.TuckConfig().cube_distance * 100:.0f} cm of the prism, so that it "
                             "does not land on the cube (cnrl_suite.finger_tuck)")


def add_takeover_argument(parser) -> None:
    parser.add_argument('--takeover', choices=library.TAKEOVERS, default='none',
                        help="what follows a learned Orient that has not reached its goal in "
                             f"{takeover.TakeoverConfig().patience} steps: 'none', it runs on to its step limit "
                             "(default), or 'scripted', the scripted Orient takes over from there and the "
                             "scripted Lift follows it (cnrl_suite.takeover; needs --concepts learned)")


def add_checkpoint_arguments(parser) -> None:
    parser.add_argument('--selector-checkpoint', default=None, type=existing_file,
                        help="a train_selector DQN checkpoint for the root (default: the root's rule)")
    parser.add_argument('--grasp-checkpoint', default=None, type=existing_file,
                        help="multilevel: a train_selector DQN checkpoint for Grasp (default: its rule)")


def checkpoints_from_arguments(args) -> dict:
    return {library.ROOT: args.selector_checkpoint, library.GRASP: args.grasp_checkpoint}


def add_deployed_network_arguments(parser, concepts_default: str = 'scripted') -> None:
    """The network a launcher runs: `--network`, `--concepts`, `--invalid-child`, `--regions`, `--recovery`,
    `--grip`, `--finger-2`, `--takeover` and the selectors' checkpoints (`network_from_arguments` builds
    it)."""
    add_network_arguments(parser, concepts_default)
    parser.add_argument('--invalid-child', choices=('mask', 'noop'), default='mask')
    add_regions_argument(parser)
    parser.add_argument('--recovery', action='store_true',
                        help='add Release and Restack to the root: Release opens the hand over a prism tipped '
                             'in it or after a missed grasp, so that the prism may be grasped again; Restack '
                             'lifts a prism Stack left on the cube off its centre and sets it down again '
                             '(cnrl_suite.recovery)')
    add_grip_argument(parser)
    add_finger_2_argument(parser)
    add_takeover_argument(parser)
    add_checkpoint_arguments(parser)


def network_from_arguments(parser, args):
    """The network `add_deployed_network_arguments`' flags name, its selectors trained where a checkpoint
    is given; a bad checkpoint ends the launcher with its error."""
    try:
        policies = learned.dqn_selector_policies(checkpoints_from_arguments(args), args.network,
                                                 args.concepts, args.invalid_child, recovery=args.recovery)
    except (ValueError, checkpointing.CheckpointError) as e:
        parser.error(str(e))
    try:
        return library.build(args.network, args.concepts, invalid_child=args.invalid_child, regions=args.regions,
                             recovery=args.recovery, grip=args.grip, finger_2=args.finger_2,
                             takeover=args.takeover, **policies)
    except ValueError as e:  # A takeover of concepts that are not learned.
        parser.error(str(e))


def policy_summary(args) -> dict:
    """`evaluation.policy_summary` of the network flags, for a launcher's JSON."""
    return evaluation.policy_summary(args.network, args.concepts, checkpoints_from_arguments(args),
                                     recovery=getattr(args, 'recovery', False))


def add_backend_arguments(parser) -> None:
    """`--backend local|ray` and `--ray-address`: where a launcher's workers run."""
    parser.add_argument('--backend', choices=ray_runtime.BACKENDS, default='local',
                        help="where workers run: 'local' processes (default) or 'ray' actors")
    parser.add_argument('--ray-address', default=None, metavar='auto|HOST:PORT',
                        help='with --backend ray, the cluster to join (default: a running local Ray '
                             'instance, else a new one on this machine)')
