"""End-to-end smoke runs of the task launchers on tiny budgets."""

import json
import os
import subprocess
import sys

import matplotlib.image

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(*args):
    env = dict(os.environ, MUJOCO_GL=os.environ.get('MUJOCO_GL', 'egl'))
    return subprocess.run([sys.executable, '-m', *args], cwd=_REPO, env=env, check=True,
                          capture_output=True, text=True, timeout=600)


def test_bench_env_reports_ratios(tmp_path):
    out = tmp_path / 'bench.json'
    result = _run('launch.bench_env', '--tasks', 'orient,grasp_and_stack', '--steps', '200',
                  '--rounds', '1', '--json', str(out))
    assert 'grasp_and_stack' in result.stdout
    figures = json.loads(out.read_text())
    for name in ('orient', 'grasp_and_stack'):  # Figures are reported, never judged: no timing asserts.
        row = figures['tasks'][name]
        for key in ('steps_per_second', 'ceiling', 'ratio_to_ceiling', 'reset_ms',
                    'ratio_to_dm_control_stack'):
            assert row[key] > 0, key
        assert row['mean_episode_steps'] > 0
    assert figures['dm_control_stack_steps_per_second'] > 0


def test_bench_env_rejects_unknown_tasks():
    result = subprocess.run([sys.executable, '-m', 'launch.bench_env', '--tasks', 'pour'], cwd=_REPO,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode != 0
    assert "unknown task 'pour'" in result.stderr


def test_render_frames_writes_images(tmp_path):
    _run('launch.render_frames', '--out', str(tmp_path))
    names = sorted(os.listdir(tmp_path))
    assert names == sorted(f'{task}_{camera}.png' for task in ('orient', 'lift', 'stack', 'grasp_and_stack')
                           for camera in ('front', 'side'))
    image = matplotlib.image.imread(tmp_path / 'stack_front.png')
    assert image.shape[:2] == (480, 640)
    assert image[..., :3].std() > 0.05  # A scene, not a blank frame.
