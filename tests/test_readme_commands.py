"""Every launcher command the README gives, and every command a shipped concept's provenance records,
parses as written; every file a README command reads exists in the repository or is written by a
command before it (the main job, or a training run's `--out`).

Running them all takes from a minute (`bench_env`, `baselines`) to hours (a million TRPO samples), so
the tests under `tests/launch/` run each launcher end to end on tiny budgets; the README says how long
each command takes as written.
"""

import argparse
import glob
import importlib
import json
import os
import re
import shlex

import pytest

from launch import common

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_MAIN_JOB_WRITES = ('outputs/',)
_INPUT_FLAGS = ('--checkpoint', '--selector-checkpoint', '--grasp-checkpoint', '--run', '--init-from')


class _Parsed(Exception):
    def __init__(self, namespace):
        super().__init__()
        self.namespace = namespace


def readme_commands(path=os.path.join(_REPO, 'README.md')):
    """Each `python -m launch.NAME ...` command in code spans and shell blocks, seeds `S` set to 0."""
    with open(path) as f:
        text = f.read()
    shell_lines = [line for block in re.findall(r'```sh\n(.*?)```', text, re.S) for line in block.splitlines()]
    spans = re.findall(r'`([^`]+)`', re.sub(r'```.*?```', '', text, flags=re.S))
    commands = []
    for command in shell_lines + [' '.join(span.split()) for span in spans]:
        match = re.search(r'python -m (launch\.[a-z_]+)(.*)', command)
        if not match or match.group(1) == 'launch.NAME':
            continue
        argv = ['0' if word == 'S' else re.sub(r'-S(/|$)', r'-0\1', word) for word in shlex.split(match.group(2))]
        commands.append((match.group(1), argv))
    return commands


def _parse_only(module, argv, monkeypatch):
    original = argparse.ArgumentParser.parse_args

    def parse_args(parser, args=None, namespace=None):
        raise _Parsed(original(parser, args, namespace))

    monkeypatch.setattr(argparse.ArgumentParser, 'parse_args', parse_args)
    # Files a command reads may be written by one before it (the last test checks that they are).
    monkeypatch.setattr(common, 'existing_file', str)
    monkeypatch.setattr(common, 'existing_folder', str)
    with pytest.raises(_Parsed) as parsed:
        importlib.import_module(module).main(argv)
    return parsed.value.namespace


def test_the_readme_gives_every_kind_of_command():
    modules = {module for module, _ in readme_commands()}
    assert {'launch.main', 'launch.train_concept', 'launch.train_selector', 'launch.evaluate',
            'launch.render_episode', 'launch.bench_env', 'launch.baselines'} <= modules


@pytest.mark.parametrize('index', range(len(readme_commands())))
def test_each_readme_command_parses_as_written(index, monkeypatch):
    module, argv = readme_commands()[index]
    _parse_only(module, argv, monkeypatch)


def test_each_file_a_readme_command_reads_exists_or_an_earlier_command_writes_it():
    written = list(_MAIN_JOB_WRITES)
    for module, argv in readme_commands():
        for flag, value in zip(argv, argv[1:]):
            if flag in _INPUT_FLAGS:
                source = value if flag == '--run' else os.path.dirname(value) + '/'
                assert (os.path.exists(os.path.join(_REPO, value))
                        or any(source.startswith(w) for w in written)), (module, flag, value)
        if '--out' in argv:
            written.append(argv[argv.index('--out') + 1].rstrip('/') + '/')


def shipped_commands():
    """The commands each shipped concept's provenance (`assets/weights/*.json`) says made it."""
    commands = []
    for path in sorted(glob.glob(os.path.join(_REPO, 'assets', 'weights', '*.json'))):
        with open(path) as f:
            provenance = json.load(f)
        for command in provenance['commands'] + provenance.get('recorded_starts_commands', []):
            words = shlex.split(command)
            if words[:2] == ['python', '-m'] and words[2].startswith('launch.'):
                commands.append((words[2], words[3:]))
    return commands


@pytest.mark.parametrize('index', range(len(shipped_commands())))
def test_each_shipped_concepts_command_parses_as_written(index, monkeypatch):
    module, argv = shipped_commands()[index]
    _parse_only(module, argv, monkeypatch)
