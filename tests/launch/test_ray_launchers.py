"""train_concept and evaluate with `--backend ray`: the local backend's results, end to end."""

import json

import pytest

from launch import evaluate
from launch import train_concept

pytestmark = [pytest.mark.ray, pytest.mark.xdist_group('ray')]


def test_train_concept_on_ray_writes_what_local_processes_write(ray_local, tmp_path):
    common = ['--concept', 'orient', '--steps', '512', '--trpo', 'timesteps_per_batch=256', '--eval-every', '1',
              '--eval-episodes', '1', '--workers', '2', '--no-progress', '--seed', '3']
    local = train_concept.main(common + ['--out', str(tmp_path / 'local')])
    on_ray = train_concept.main(common + ['--out', str(tmp_path / 'ray'), '--backend', 'ray'])
    assert on_ray['env_steps'] == local['env_steps'] == 512
    read = lambda name: json.loads((tmp_path / name / 'progress.json').read_text())
    assert read('ray')['updates'] == read('local')['updates']  # Every update's return, KL, entropy, loss.
    assert read('ray')['evaluations'] == read('local')['evaluations']
    assert 'ray' in ' '.join(read('ray')['commands'])


def test_evaluate_on_ray_prints_the_serial_result(ray_local, tmp_path, capsys):
    flags = ['--network', 'flat', '--concepts', 'scripted', '--episodes', '5', '--seed', '4', '--no-progress']
    serial = evaluate.main(flags + ['--json', str(tmp_path / 'serial.json')])
    sharded = evaluate.main(flags + ['--backend', 'ray', '--workers', '3', '--json', str(tmp_path / 'ray.json')])
    speed = ('steps_per_second', 'wall_seconds')
    assert {k: v for k, v in sharded.items() if k not in speed} == {k: v for k, v in serial.items() if k not in speed}
    with pytest.raises(SystemExit):
        evaluate.main(flags + ['--backend', 'spark'])
    assert "invalid choice: 'spark'" in capsys.readouterr().err
