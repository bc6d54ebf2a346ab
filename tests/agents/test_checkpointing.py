"""Tests for agents.checkpointing: round trips, atomicity, and clear failures."""

import dataclasses
import os

import numpy as np
import pytest

from agents import checkpointing
from agents.checkpointing import CheckpointError


@dataclasses.dataclass(frozen=True)
class _Config:
    lr: float = 1e-3
    sizes: tuple = (64, 64)


def _save(path, **kwargs):
    args = dict(agent='toy', config=checkpointing.config_to_dict(_Config()),
                arrays={'w': np.arange(6, dtype=np.float32).reshape(2, 3),
                        'step': np.asarray(7, np.int32)},
                extra={'counter': 3, 'rng': {'state': 2 ** 100 + 1}})
    args.update(kwargs)
    checkpointing.save(path, **args)


def test_round_trip(tmp_path):
    path = str(tmp_path / 'ckpt.npz')
    _save(path)
    ckpt = checkpointing.load(path, agent='toy', config_cls=_Config)
    np.testing.assert_array_equal(ckpt.arrays['w'], np.arange(6).reshape(2, 3))
    assert ckpt.arrays['w'].dtype == np.float32
    assert int(ckpt.arrays['step']) == 7
    assert ckpt.extra == {'counter': 3, 'rng': {'state': 2 ** 100 + 1}}
    assert checkpointing.config_from_dict(_Config, ckpt.config) == _Config()


def test_atomic_write_leaves_no_temp_files(tmp_path):
    path = str(tmp_path / 'ckpt.npz')
    _save(path)
    _save(path, extra={'counter': 4})  # Overwrite.
    assert os.listdir(tmp_path) == ['ckpt.npz']
    assert checkpointing.load(path, agent='toy').extra['counter'] == 4


def test_failed_write_keeps_old_file_and_removes_temp(tmp_path, monkeypatch):
    path = str(tmp_path / 'ckpt.npz')
    _save(path)
    before = open(path, 'rb').read()

    def exploding_savez(f, **kwargs):
        f.write(b'partial garbage')
        raise OSError('disk full')

    monkeypatch.setattr(checkpointing.np, 'savez', exploding_savez)
    with pytest.raises(OSError, match='disk full'):
        _save(path, extra={'counter': 99})
    assert os.listdir(tmp_path) == ['ckpt.npz']
    assert open(path, 'rb').read() == before


def test_object_arrays_rejected(tmp_path):
    with pytest.raises(ValueError, match="'bad'"):
        _save(str(tmp_path / 'c.npz'), arrays={'bad': np.array([{}, None], dtype=object)})
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('corruption', ['truncate', 'garbage', 'empty'])
def test_corrupt_file_raises_checkpoint_error(tmp_path, corruption):
    path = str(tmp_path / 'ckpt.npz')
    _save(path)
    data = open(path, 'rb').read()
    with open(path, 'wb') as f:
        if corruption == 'truncate':
            f.write(data[:len(data) // 2])
        elif corruption == 'garbage':
            f.write(os.urandom(len(data)))
    with pytest.raises(CheckpointError, match='corrupt') as info:
        checkpointing.load(path, agent='toy')
    assert path in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match='no such file'):
        checkpointing.load(str(tmp_path / 'nope.npz'), agent='toy')


def test_wrong_version_raises(tmp_path, monkeypatch):
    path = str(tmp_path / 'ckpt.npz')
    monkeypatch.setattr(checkpointing, 'FORMAT_VERSION', 999)
    _save(path)
    monkeypatch.undo()
    with pytest.raises(CheckpointError, match='format version 999'):
        checkpointing.load(path, agent='toy')


def test_wrong_agent_kind_raises(tmp_path):
    path = str(tmp_path / 'ckpt.npz')
    _save(path)
    with pytest.raises(CheckpointError, match="holds a 'toy' agent, expected 'dqn'"):
        checkpointing.load(path, agent='dqn')


def test_wrong_config_fields_raise(tmp_path):
    path = str(tmp_path / 'ckpt.npz')
    _save(path, config={'lr': 1e-3, 'other': 1})
    with pytest.raises(CheckpointError, match=r"missing \[\], unexpected \['other'\]"):
        checkpointing.load(path, agent='toy', config_cls=_Config)

    @dataclasses.dataclass(frozen=True)
    class Required:
        lr: float
        sizes: tuple = (64, 64)
    _save(path, config={'sizes': [1]})
    with pytest.raises(CheckpointError, match=r"missing \['lr'\], unexpected \[\]"):
        checkpointing.load(path, agent='toy', config_cls=Required)


def test_fields_added_since_a_checkpoint_read_as_their_defaults(tmp_path):
    path = str(tmp_path / 'ckpt.npz')
    _save(path, config={'lr': 0.5})  # Written before `sizes` existed.
    loaded = checkpointing.load(path, agent='toy', config_cls=_Config)
    assert checkpointing.config_from_dict(_Config, loaded.config) == _Config(lr=0.5, sizes=(64, 64))


def test_plain_npz_without_header_raises(tmp_path):
    path = str(tmp_path / 'plain.npz')
    np.savez(path, w=np.zeros(3))
    with pytest.raises(CheckpointError, match='no header'):
        checkpointing.load(path, agent='toy')


def test_tree_round_trip_and_shape_mismatch(tmp_path):
    tree = {'layer': {'w': np.ones((2, 3), np.float32), 'b': np.zeros(3, np.float32)},
            'count': np.asarray(5, np.int32)}
    arrays = checkpointing.flatten_tree('state', tree)
    restored = checkpointing.unflatten_like('p', 'state', tree, arrays)
    np.testing.assert_array_equal(restored['layer']['w'], tree['layer']['w'])
    arrays[next(k for k in arrays if "'w'" in k)] = np.ones((3, 3), np.float32)
    with pytest.raises(CheckpointError, match=r"expected \(2, 3\) float32"):
        checkpointing.unflatten_like('p', 'state', tree, arrays)
    with pytest.raises(CheckpointError, match='missing array'):
        checkpointing.unflatten_like('p', 'other', tree, arrays)
