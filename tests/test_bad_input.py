"""Bad input, everywhere a user can give it, ends in one clear error naming the problem.

Configs refuse wrong types, NaN, inf and out-of-range values when they are built; launchers refuse bad
flags before any work, as argparse errors (exit status 2) that leave nothing behind; checkpoints and
recorded starts are checked when they are loaded; environments refuse use after `close`.
"""

import dataclasses
import math
import os
import re
import subprocess
import sys
import typing

import numpy as np
import pytest

from agents import checkpointing
from agents.dqn import config as dqn_config
from agents.trpo import config as trpo_config
import cnrl_suite
from cnrl_suite import concepts
from cnrl_suite import seeding
from cnrl_suite import staging
from cnrl_suite import training
from launch import evaluate
from launch import evaluate_concept
from launch import record
from launch import render_episode
from launch import train_concept
from launch import train_selector
import tasks
from tasks import grasp
from tasks import grasp_and_stack
from tasks.shared import configs
from tasks.shared import recorded_starts

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_STARTS = os.path.join(_REPO, 'assets', 'starts', 'stack_handoffs.npz')
_CONFIGS = [tasks.make_config(name).__class__ for name in tasks.TASKS] + [
    grasp.GraspConfig, staging.StagingConfig, trpo_config.TRPOConfig, dqn_config.DQNConfig,
    training.SelectorTrainingConfig]


# Configs.

@pytest.mark.parametrize('config_class', _CONFIGS + [training.ConceptTrainingConfig], ids=lambda c: c.__name__)
def test_every_numeric_field_declares_its_bound(config_class):
    assert configs.numeric_fields_without_bounds(config_class) == []


def _numeric_fields(config_class):
    hints = typing.get_type_hints(config_class)
    for field in dataclasses.fields(config_class):
        kinds = {hints[field.name]} | set(typing.get_args(hints[field.name]))
        if kinds & {int, float}:
            yield field.name, (int if int in kinds else float)


@pytest.mark.parametrize('config_class', _CONFIGS, ids=lambda c: c.__name__)
def test_every_numeric_field_refuses_nan_inf_and_text_naming_itself(config_class):
    for name, kind in _numeric_fields(config_class):
        named = re.escape(f'`{name}') + r'(\[\d+\])?` must '  # A tuple's element names its index.
        for value in (math.nan, math.inf, -math.inf, 'x', True):
            with pytest.raises(ValueError, match=named):
                config_class(**{name: value})
        if kind is int:
            with pytest.raises(ValueError, match=named + 'be an integer'):
                config_class(**{name: (2.5,) if name == 'hidden_sizes' else 2.5})


@pytest.mark.parametrize('task, overrides, message', [
    ('orient', dict(d_max=math.nan), '`d_max` must be a finite number, got nan'),
    ('orient', dict(d_max=-0.1), '`d_max` must be positive, got -0.1'),
    ('orient', dict(start_range=-0.02), '`start_range` must be >= 0, got -0.02'),
    ('orient', dict(start_joint_speed=math.nan), '`start_joint_speed` must be a finite number, got nan'),
    ('orient', dict(grasp_axes='y'), "`grasp_axes` must be a tuple, got 'y'"),
    ('orient', dict(grasp_axes=('w',)), "`grasp_axes[0]` must be one of 'x', 'y', 'z', got 'w'"),
    ('lift', dict(lift_height=-0.05), '`lift_height` must be positive, got -0.05'),
    ('lift', dict(lift_height=0), '`lift_height` must be positive, got 0'),
    ('lift', dict(lift_height=math.inf), '`lift_height` must be a finite number, got inf'),
    ('lift', dict(lift_height='x'), "`lift_height` must be a number, got 'x'"),
    ('lift', dict(cylinder_radius=-1), '`cylinder_radius` must be positive, got -1'),
    ('lift', dict(step_limit=-3), '`step_limit` must be >= 1, got -3'),
    ('lift', dict(step_limit=2.5), '`step_limit` must be an integer, got 2.5'),
    ('lift', dict(step_limit=0), '`step_limit` must be >= 1, got 0'),
    ('lift', dict(step_limit='50'), "`step_limit` must be an integer, got '50'"),
    ('lift', dict(tip_limit=-5.0), '`tip_limit` must be in (0, 180] or None, got -5.0'),
    ('lift', dict(recorded_starts=3), '`recorded_starts` must be a string or a tuple or None, got 3'),
    ('lift', dict(pinch_grip_width=0.2), '`pinch_grip_width` = 0.2 must be below `p_max` = 0.105'),
    ('stack', dict(start_tilt=math.nan), '`start_tilt` must be a finite number, got nan'),
    ('stack', dict(grasp_heights=()), '`grasp_heights` must hold at least one height'),
    ('stack', dict(signed_finger_line='yes'), "`signed_finger_line` must be True or False, got 'yes'"),
    ('grasp_and_stack', dict(start_pinch_pos=(0.0, 0.1)), '`start_pinch_pos` must hold 3 values'),
])
def test_task_configs_refuse_bad_values(task, overrides, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        cnrl_suite.load(task, seed=0, **overrides)


def test_values_of_the_right_kind_are_normalised():
    config = tasks.make_config('lift', lift_height=1, step_limit=np.int64(40))
    assert type(config.lift_height) is float and config.lift_height == 1.0
    assert type(config.step_limit) is int and config.step_limit == 40
    assert trpo_config.TRPOConfig(hidden_sizes=[32, 16]).hidden_sizes == (32, 16)  # As JSON stores it.
    assert tasks.make_config('orient', turn_away_margin=None).turn_away_margin is None


def test_a_config_class_without_a_bound_is_a_mistake_in_the_class():
    @dataclasses.dataclass(frozen=True)
    class Unbounded:
        size: int = 1

        def __post_init__(self):
            configs.check_fields(self)

    with pytest.raises(TypeError, match='declares no bound for `size`'):
        Unbounded()


def test_training_configs_refuse_bad_counts_and_choices():
    with pytest.raises(ValueError, match=re.escape('`eval_episodes` must be >= 1, got 0')):
        training.ConceptTrainingConfig('lift', steps=1024, eval_episodes=0)
    with pytest.raises(ValueError, match=re.escape('`target_success` must be in [0, 1] or None, got 2.0')):
        training.ConceptTrainingConfig('lift', steps=1024, target_success=2.0)
    with pytest.raises(ValueError, match=re.escape('`lift_height` must be positive, got -0.05')):
        training.ConceptTrainingConfig('lift', steps=1024, task_overrides=dict(lift_height=-0.05))
    with pytest.raises(ValueError, match=re.escape("`regions` must be one of 'deployment', 'training'")):
        training.SelectorTrainingConfig(regions='everywhere')


# Seeds.

@pytest.mark.parametrize('seed', ['abc', 1.5, -1, 2 ** 40, [1, 2], True, np.float64(3.0)], ids=repr)
def test_seeds_outside_zero_to_two_to_the_32_are_refused(seed):
    with pytest.raises(ValueError, match=re.escape('`seed` must be')):
        cnrl_suite.load('orient', seed=seed)
    with pytest.raises(ValueError, match=re.escape('`seed` must be')):
        seeding.derive(seed, 'evaluation')


def test_seeds_at_the_ends_of_the_range_are_accepted():
    for seed in (0, np.int64(7), 2 ** 32 - 1, np.random.RandomState(3), None):
        cnrl_suite.load('orient', seed=seed).close()


# Launchers: each refusal is an argparse error before any work, and leaves nothing behind.

def _refused(main, argv, capsys, message):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize('main, argv, message', [
    (train_concept.main, ['--concept', 'lift', '--steps', '0'], 'argument --steps: must be 1 or more, got 0'),
    (train_concept.main, ['--concept', 'lift', '--steps', '1024', '--eval-every', '0'],
     'argument --eval-every: must be 1 or more, got 0'),
    (train_concept.main, ['--concept', 'lift', '--steps', '1024', '--eval-episodes', '0'],
     'argument --eval-episodes: must be 1 or more, got 0'),
    (train_concept.main, ['--concept', 'lift', '--steps', '1024', '--set', 'lift_height=-0.05'],
     '`lift_height` must be positive, got -0.05'),
    (train_concept.main, ['--concept', 'lift', '--steps', '1024', '--seed', '-1'], 'argument --seed'),
    (train_concept.main, ['--concept', 'lift', '--steps', '1024', '--seed', str(2 ** 40)], 'argument --seed'),
    (train_concept.main, ['--concept', 'lift', '--steps', '1024', '--trpo', 'max_kl=1e999'],
     '`max_kl` must be a finite number, got inf'),
    (train_concept.main, ['--concept', 'stack', '--steps', '1024', '--set', "recorded_starts='none.npz'"],
     "recorded starts 'none.npz' do not exist"),
    (train_selector.main, ['--eval-every', '0'], 'argument --eval-every: must be 1 or more, got 0'),
    (train_selector.main, ['--eval-episodes', '0'], 'argument --eval-episodes: must be 1 or more, got 0'),
    (train_selector.main, ['--max-env-steps', '-5'], 'argument --max-env-steps: must be 1 or more, got -5'),
    (train_selector.main, ['--dqn', 'discount=1.5'], '`discount` must be in [0, 1], got 1.5'),
    (evaluate.main, ['--episodes', '0'], 'argument --episodes: must be 1 or more, got 0'),
    (evaluate.main, ['--episodes', '-2'], 'argument --episodes: must be 1 or more, got -2'),
    (evaluate.main, ['--seed', 'abc'], "argument --seed: a seed is an integer in [0, 2**32), got 'abc'"),
    (evaluate.main, ['--selector-checkpoint', 'no/such/dqn.npz'],
     "argument --selector-checkpoint: no file 'no/such/dqn.npz'"),
    (evaluate_concept.main, ['--concept', 'lift', '--checkpoint', 'no/such/trpo.npz'],
     "argument --checkpoint: no file 'no/such/trpo.npz'"),
    (evaluate_concept.main, ['--concept', 'lift', '--checkpoint', _STARTS, '--episodes', '0'],
     'argument --episodes: must be 1 or more, got 0'),
    (record.main, ['--episode', '-1'], 'argument --episode: must be 0 or more, got -1'),
    (render_episode.main, ['--every', '0'], 'argument --every: must be 1 or more, got 0'),
])
def test_launchers_refuse_bad_flags_before_any_work(main, argv, message, tmp_path, capsys):
    out = tmp_path / 'out'
    if main in (train_concept.main, train_selector.main):
        argv = argv + ['--out', str(out)]
    if main in (record.main, render_episode.main):
        argv = argv + ['--out', str(out / ('x.rrd' if main is record.main else 'x.mp4'))]
    _refused(main, argv, capsys, message)
    assert not out.exists()


def test_output_paths_are_checked_before_any_work(tmp_path, capsys):
    a_file = tmp_path / 'a_file'
    a_file.write_text('')
    _refused(train_concept.main, ['--concept', 'lift', '--steps', '1024', '--out', str(a_file)], capsys,
             f"argument --out: '{a_file}' is a file, not a folder")
    _refused(train_selector.main, ['--out', str(a_file / 'run')], capsys,
             f"argument --out: cannot create '{a_file / 'run'}'")
    _refused(evaluate.main, ['--json', str(tmp_path)], capsys, f"argument --json: '{tmp_path}' is a folder")
    _refused(record.main, ['--out', '/proc/timeline.rrd'], capsys, "'/proc' is not writable")
    _refused(evaluate_concept.main, ['--concept', 'lift', '--checkpoint', str(tmp_path)], capsys,
             f"argument --checkpoint: '{tmp_path}' is a folder, not a file")


def test_a_refused_launch_prints_no_traceback(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'launch.train_concept', '--concept', 'lift', '--steps',
                             '1024', '--out', str(tmp_path / 'run'), '--set', 'lift_height=-0.05'],
                            cwd=_REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    assert '`lift_height` must be positive, got -0.05' in result.stderr
    assert not (tmp_path / 'run').exists()


# Checkpoints.

def test_checkpoints_holding_nan_are_refused_naming_the_array(tmp_path):
    path = str(tmp_path / 'nan.npz')
    checkpointing.save(path, agent='dqn', config={}, arrays={'online/w': np.array([1.0, np.nan])})
    with pytest.raises(checkpointing.CheckpointError, match=re.escape("array 'online/w' holds NaN")):
        checkpointing.load(path, agent='dqn')


def test_evaluate_concept_answers_a_corrupt_checkpoint_with_an_argparse_error(tmp_path, capsys):
    corrupt = tmp_path / 'trpo.npz'
    corrupt.write_bytes(b'not a zip')
    _refused(evaluate_concept.main, ['--concept', 'lift', '--checkpoint', str(corrupt), '--episodes', '1'],
             capsys, f"checkpoint '{corrupt}': corrupt or unreadable")


# Recorded starts.

def _corrupt_starts(tmp_path):
    data = open(_STARTS, 'rb').read()
    files = {'zero-byte': b'', 'truncated': data[:len(data) // 2],
             'corrupted': data[:100] + bytes(100) + data[200:]}
    paths = {}
    for name, content in files.items():
        paths[name] = tmp_path / f'{name}.npz'
        paths[name].write_bytes(content)
    paths['npy'] = tmp_path / 'states.npy'
    np.save(paths['npy'], np.zeros((3, 23)))
    return paths


def test_corrupt_recorded_starts_are_refused_naming_the_file(tmp_path):
    for name, path in _corrupt_starts(tmp_path).items():
        with pytest.raises(ValueError, match=re.escape(f"recorded starts '{path}' are corrupt or not an npz")):
            recorded_starts.RecordedStarts(str(path))


def test_recorded_starts_of_another_world_are_refused_when_the_task_is_loaded(tmp_path):
    stored = dict(np.load(_STARTS))
    stored['qvel'] = stored['qvel'][:, :-1]
    path = tmp_path / 'narrow.npz'
    np.savez(path, **stored)
    env = tasks.load('stack', seed=0)
    model = env.physics.model
    with pytest.raises(ValueError, match=f'have qvel of size {model.nv - 1}, this model {model.nv}: they were'):
        tasks.load('stack', seed=0, recorded_starts=str(path))


# Environments and networks.

def test_close_is_idempotent_and_use_after_close_is_a_clear_error():
    env = cnrl_suite.load('lift', seed=0)
    env.reset()
    env.close()
    env.close()
    with pytest.raises(RuntimeError, match='this environment is closed'):
        env.reset()
    with pytest.raises(RuntimeError, match='this environment is closed'):
        env.step(env.action_spec().generate_value())


def test_complex_and_text_actions_are_refused():
    env = cnrl_suite.load('lift', seed=0)
    env.reset()
    spec = env.action_spec()
    with pytest.raises(ValueError, match='action must hold real numbers, got dtype complex128'):
        env.step(np.zeros(spec.shape) + 1j)
    with pytest.raises(ValueError, match='action must hold real numbers'):
        env.step(np.array(['0'] * spec.shape[0]))


def test_a_selector_given_one_name_as_its_children_is_refused():
    definition = grasp_and_stack.GraspAndStackConcept(grasp_and_stack.GraspAndStackConfig())
    with pytest.raises(ValueError, match="`children` must be a sequence of concept names, got 'orient'"):
        concepts.SelectorConcept(definition, 'orient')
    with pytest.raises(ValueError, match='each once'):
        concepts.SelectorConcept(definition, ['orient', 'orient'])


def test_written_files_get_the_mode_of_a_plain_open(tmp_path):
    path = str(tmp_path / 'c.npz')
    checkpointing.save(path, agent='dqn', config={}, arrays={'w': np.zeros(2)})
    plain = tmp_path / 'plain'
    plain.write_text('')
    assert os.stat(path).st_mode & 0o777 == os.stat(plain).st_mode & 0o777
