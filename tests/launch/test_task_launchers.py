"""End-to-end smoke runs of the task launchers on tiny budgets."""

import json
import os
import subprocess
import sys

import matplotlib.image
import numpy as np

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
        assert row['physics_us_in_loop'] > 0 and row['ceiling_us'] > 0
        # Each round's bound counts only part of the same wall time, so it is never below the ratio.
        assert row['ratio_without_step_python'] >= row['ratio_to_ceiling']
    assert figures['dm_control_stack_steps_per_second'] > 0
    # Starts whose IK missed are drawn again: counted, not logged as errors or IK warnings.
    redraws = {name: figures['tasks'][name]['start_redraws'] for name in ('orient', 'grasp_and_stack')}
    assert all(count >= 0 for count in redraws.values())
    assert 'ERROR' not in result.stderr and 'Failed to converge' not in result.stderr
    assert (f"start states drawn again where their IK missed: orient {redraws['orient']}, "
            f"grasp_and_stack {redraws['grasp_and_stack']}") in result.stdout


def test_a_launcher_prints_no_display_or_deprecation_warnings(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ('MUJOCO_GL', 'DISPLAY')}  # A bare headless shell.
    result = subprocess.run([sys.executable, '-m', 'launch.evaluate', '--concepts', 'learned', '--episodes', '1',
                             '--no-progress'], cwd=_REPO, env=env, check=True, capture_output=True, text=True,
                            timeout=600)
    assert 'GLFWError' not in result.stderr and 'DISPLAY' not in result.stderr
    assert 'DeprecationWarning' not in result.stderr, result.stderr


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


def test_render_episode_writes_an_annotated_video(tmp_path):
    out = tmp_path / 'episode.gif'
    result = _run('launch.render_episode', '--concepts', 'scripted', '--seed', '1', '--out', str(out),
                  '--every', '5', '--size', '160x120')
    assert f'video: {out}' in result.stdout and 'episode 0: success' in result.stdout
    from PIL import Image  # pylint: disable=g-import-not-at-top
    with Image.open(out) as video:
        steps = int(result.stdout.split(' in ')[1].split()[0])
        assert video.size == (160, 120) and video.n_frames == -(-steps // 5)  # Steps 1, 6, 11, ...
        frame = np.asarray(video.convert('RGB'))
    assert (frame[6, 3] == 0).all() and frame[..., :3].std() > 10  # The label's black box, on a scene.


def test_render_episode_refuses_other_files(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'launch.render_episode', '--concepts', 'scripted',
                             '--out', str(tmp_path / 'x.avi')], cwd=_REPO, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 2 and "--out must be an .mp4 or a .gif file, got" in result.stderr
