"""launch.sweep: one Ray task per seed, finished seeds skipped and unfinished ones resumed, then the
plotting launchers' summary."""

import json

import pytest

from cnrl_suite import sweep
from launch import sweep as sweep_launcher

pytestmark = [pytest.mark.ray, pytest.mark.xdist_group('ray')]

_SELECTOR = ['train_selector', '--network', 'flat', '--concepts', 'scripted', '--max-env-steps', '200',
             '--eval-every', '2', '--eval-episodes', '1']


def test_seed_lists_parse_and_bad_ones_are_named():
    assert sweep.parse_seeds('0-3') == [0, 1, 2, 3]
    assert sweep.parse_seeds('7,0,2-3,2') == [0, 2, 3, 7]
    with pytest.raises(ValueError, match="the seed range '5-2' is empty"):
        sweep.parse_seeds('5-2')
    with pytest.raises(ValueError, match="integers separated by commas, got 'a-b'"):
        sweep.parse_seeds('a-b')
    with pytest.raises(ValueError, match='--out is set by the sweep for each seed'):
        sweep.check_flags('train_concept', ['--concept', 'lift', '--out=x'])
    with pytest.raises(ValueError, match="a sweep runs one of .*, got 'evaluate'"):
        sweep.check_flags('evaluate', [])
    with pytest.raises(ValueError, match='a sweep of baselines trains an agent: give --agent'):
        sweep.check_flags('baselines', ['--task', 'lift'])


def test_a_selector_sweep_runs_each_seed_resumes_the_unfinished_and_summarizes(ray_local, tmp_path, capsys):
    out = tmp_path / 'sweep'
    first = sweep_launcher.main(['--seeds', '0-1', '--out', str(out), '--', *_SELECTOR])
    assert (first.ran, first.already_finished, first.failed) == ([0, 1], [], {})
    printed = capsys.readouterr().out
    assert '2 of 2 seeds finished (0 before this run)' in printed and '"seeds": 2' in printed
    summary = json.loads((out / 'summary.json').read_text())
    assert len(summary['per_seed']) == 2 and (out / 'selector_curve.png').stat().st_size > 0
    for seed in (0, 1):
        result = json.loads((out / f'seed-{seed}' / 'result.json').read_text())
        assert result['seed'] == seed and result['env_steps'] >= 200
    # Seed 1 killed before it finished: only it runs again, resuming its run.
    (out / 'seed-1' / 'result.json').unlink()
    kept = (out / 'seed-0' / 'result.json').stat().st_mtime_ns
    second = sweep_launcher.main(['--seeds', '0-1', '--out', str(out), '--', *_SELECTOR])
    assert (second.ran, second.already_finished) == ([1], [0])
    assert (out / 'seed-0' / 'result.json').stat().st_mtime_ns == kept
    assert 'resuming from' in (out / 'seed-1' / 'log.txt').read_text()
    recorded = json.loads((out / 'sweep.json').read_text())
    assert recorded['ran'] == [1] and recorded['already_finished'] == [0]


def test_a_seed_that_fails_is_reported_and_the_sweep_exits_1(ray_local, tmp_path, capsys):
    out = tmp_path / 'bad'
    with pytest.raises(SystemExit) as exit_info:
        sweep_launcher.main(['--seeds', '3', '--out', str(out), '--', *_SELECTOR, '--dqn', 'learning_start=5'])
    assert exit_info.value.code == 1
    printed = capsys.readouterr().out
    assert 'seed 3 failed:' in printed and 'learning_start' in printed and 'log.txt' in printed
    assert json.loads((out / 'sweep.json').read_text())['failed'].keys() == {'3'}


def test_a_concept_sweep_ends_with_the_concept_plot(ray_local, tmp_path, capsys):
    out = tmp_path / 'orient'
    result = sweep_launcher.main(['--seeds', '0-1', '--out', str(out), '--', 'train_concept', '--concept',
                                  'orient', '--steps', '512', '--trpo', 'timesteps_per_batch=256',
                                  '--eval-every', '2', '--eval-episodes', '1'])
    assert result.finished == [0, 1]
    printed = capsys.readouterr().out
    assert 'wrote' in printed and '(2 runs)' in printed and 'samples to 95% by seed' in printed
    assert (out / 'concept_curve.png').stat().st_size > 0
    assert json.loads((out / 'seed-0' / 'result.json').read_text())['env_steps'] == 512
    assert ' '.join(json.loads((out / 'sweep.json').read_text())['flags']).endswith('--workers 0')


def test_a_baseline_sweep_summarizes_steps_to_95_and_wall_times(ray_local, tmp_path, capsys):
    out = tmp_path / 'dqn'
    result = sweep_launcher.main(['--seeds', '4', '--cpus-per-seed', '2', '--out', str(out), '--', 'baselines',
                                  '--agent', 'dqn', '--selector', 'root', '--steps', '150', '--eval-every', '150',
                                  '--eval-episodes', '1'])
    assert (result.ran, result.failed) == ([4], {})
    summary = json.loads((out / 'summary.json').read_text())
    assert (summary['agent'], summary['target'], summary['seeds']) == ('dqn', 'grasp_and_stack', 1)
    seed = summary['per_seed'][0]
    assert seed['seed'] == 4 and seed['env_steps'] >= 150 and seed['wall_seconds'] > 0
    assert seed['untrained_success_rate'] in (0.0, 1.0)  # One episode before training.
    assert (out / 'selector_curve.png').stat().st_size > 0 and '"mean_wall_seconds"' in capsys.readouterr().out


def test_the_sweep_refuses_flags_it_sets(tmp_path, capsys):
    with pytest.raises(SystemExit):
        sweep_launcher.main(['--seeds', '0-1', '--out', str(tmp_path), '--', *_SELECTOR, '--seed', '4'])
    assert '--seed is set by the sweep for each seed' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        sweep_launcher.main(['--seeds', '0-1', '--out', str(tmp_path)])
    assert 'name the launcher after --' in capsys.readouterr().err
