"""End-to-end smoke runs of evaluate, record and train_selector on tiny budgets, resume included."""

import json
import os
import signal
import subprocess
import sys
import time

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _command(*args):
    return [sys.executable, '-m', *args]


def _run(*args):
    return subprocess.run(_command(*args), cwd=_REPO, check=True, capture_output=True, text=True,
                          timeout=600)


def test_evaluate_writes_the_summary(tmp_path):
    out = tmp_path / 'eval.json'
    result = _run('launch.evaluate', '--network', 'flat', '--concepts', 'scripted', '--episodes', '3',
                  '--seed', '0', '--json', str(out), '--no-progress')
    assert 'succeeded' in result.stdout
    summary = json.loads(out.read_text())
    for key in ('episodes', 'successes', 'success_rate', 'env_steps', 'failures', 'activations'):
        assert key in summary
    assert summary['episodes'] == 3
    assert summary['successes'] + sum(summary['failures'].values()) == 3
    assert sum(summary['failure_causes'].values()) == sum(summary['failures'].values())
    assert summary['activations']['staging_1'] >= 3


def test_record_writes_a_recording(tmp_path):
    out = tmp_path / 'episode.rrd'
    result = _run('launch.record', '--network', 'multilevel', '--concepts', 'scripted', '--seed', '2',
                  '--out', str(out))
    assert out.stat().st_size > 10_000
    assert 'episode 0:' in result.stdout


def test_learned_concepts_without_weights_say_how_to_get_them(tmp_path):
    result = subprocess.run(_command('launch.evaluate', '--concepts', 'learned', '--episodes', '1',
                                     '--no-progress'), cwd=_REPO, capture_output=True, text=True,
                            timeout=600, env=dict(os.environ, CNRL_WEIGHTS_DIR=str(tmp_path)))
    assert result.returncode != 0
    assert 'launch.train_concept' in result.stderr


def test_train_selector_runs_and_resumes(tmp_path):
    out = tmp_path / 'selector'
    args = ('launch.train_selector', '--network', 'multilevel', '--concepts', 'scripted', '--seed', '0',
            '--out', str(out), '--eval-every', '2', '--eval-episodes', '1', '--no-progress')
    _run(*args, '--max-env-steps', '400')
    first = json.loads((out / 'result.json').read_text())
    for key in ('env_steps_to_95', 'decisions_to_95', 'env_steps', 'decisions', 'final_success_rate',
                'eval_env_steps', 'agent_share_of_wall_time'):
        assert key in first
    assert first['env_steps'] >= 400
    assert (out / 'metrics.csv').exists() and (out / 'learning_curve.png').exists()
    resumed = _run(*args, '--max-env-steps', '800')
    assert 'resuming from' in resumed.stdout
    second = json.loads((out / 'result.json').read_text())
    assert second['env_steps'] >= 800
    assert second['episodes'] > first['episodes']


def test_train_selector_resumes_after_a_kill(tmp_path):
    out = tmp_path / 'selector'
    args = _command('launch.train_selector', '--network', 'flat', '--concepts', 'scripted', '--seed', '1',
                    '--out', str(out), '--eval-every', '1', '--eval-episodes', '1', '--no-progress',
                    '--max-env-steps', '100000')
    process = subprocess.Popen(args, cwd=_REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    try:
        while time.time() < deadline:
            if (out / 'progress.json').exists():
                progress = json.loads((out / 'progress.json').read_text())
                if progress['episodes'] >= 2:
                    break
            time.sleep(0.5)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    killed_at = json.loads((out / 'progress.json').read_text())['episodes']
    assert killed_at >= 2
    args[args.index('100000')] = '1'
    resumed = subprocess.run(args, cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    assert f'resuming from {out / "dqn.npz"}: {killed_at} episodes' in resumed.stdout
