"""End-to-end smoke runs of evaluate, record, handoffs, train_selector and bench_selector on tiny budgets,
resume included."""

import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time

import pytest

from agents import checkpointing
from cnrl_suite import evaluation
from cnrl_suite import hierarchy
from cnrl_suite import library
from tasks.shared.concept import Outcome

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _command(*args):
    return [sys.executable, '-m', *args]


def _run(*args, env=None):
    return subprocess.run(_command(*args), cwd=_REPO, check=True, capture_output=True, text=True,
                          timeout=600, env=env)


def test_evaluate_writes_the_summary(tmp_path):
    out = tmp_path / 'eval.json'
    result = _run('launch.evaluate', '--network', 'flat', '--concepts', 'scripted', '--episodes', '3',
                  '--seed', '0', '--grip', 'firm', '--finger-2', 'tucked', '--json', str(out), '--no-progress')
    assert 'succeeded' in result.stdout
    summary = json.loads(out.read_text())
    assert summary['grip'] == 'firm' and summary['finger_2'] == 'tucked'
    for key in ('episodes', 'successes', 'success_rate', 'env_steps', 'failures', 'activations'):
        assert key in summary
    assert summary['episodes'] == 3
    assert summary['successes'] + sum(summary['failures'].values()) == 3
    assert sum(summary['failure_causes'].values()) == sum(summary['failures'].values())
    assert summary['activations']['staging_1'] >= 3


def test_evaluate_takes_over_with_the_scripted_orient_and_lift_only_in_a_network_of_learned_ones(tmp_path):
    out = tmp_path / 'eval.json'
    _run('launch.evaluate', '--concepts', 'learned', '--episodes', '1', '--seed', '0', '--takeover', 'scripted',
         '--json', str(out), '--no-progress')
    summary = json.loads(out.read_text())
    assert summary['takeover'] == 'scripted' and summary['episodes'] == 1
    refused = subprocess.run(_command('launch.evaluate', '--concepts', 'scripted', '--takeover', 'scripted',
                                      '--episodes', '1', '--no-progress'),
                             cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert refused.returncode == 2
    assert "takeover 'scripted' needs the learned Orient and Lift" in refused.stderr


def test_record_writes_a_recording(tmp_path):
    out = tmp_path / 'episode.rrd'
    result = _run('launch.record', '--network', 'multilevel', '--concepts', 'scripted', '--seed', '2',
                  '--out', str(out))
    assert out.stat().st_size > 10_000
    assert 'episode 0:' in result.stdout


def test_bench_recording_reports_each_configuration_against_the_loop_alone(tmp_path):
    out = tmp_path / 'recording.json'
    result = _run('launch.bench_recording', '--concepts', 'scripted', '--episodes', '1', '--rounds', '1',
                  '--json', str(out))
    figures = json.loads(out.read_text())
    assert list(figures) == ['loop alone', 'timeline', 'timeline + front camera', 'video',
                             'timeline + front camera + video']
    assert figures['loop alone']['ratio'] == 1.0  # Figures are reported, never judged: no timing asserts.
    assert all(f['ms_per_step'] > 0 for f in figures.values())
    assert 'x loop alone' in result.stdout


def test_record_replays_a_failed_episode_that_evaluate_lists(tmp_path):
    # A copy of the shipped weights whose Orient may start only within 1 mm of its goal (`d_max`): after
    # Staging-1 no child of Grasp may start, so the episode fails the same way on every machine (a failure
    # of the shipped network moves with the machine's floating point).
    weights = tmp_path / 'weights'
    shutil.copytree(os.path.join(_REPO, 'assets', 'weights'), weights)
    orient = json.loads((weights / 'orient.json').read_text())
    orient['overrides']['d_max'] = 0.001
    (weights / 'orient.json').write_text(json.dumps(orient))
    env = dict(os.environ, CNRL_WEIGHTS_DIR=str(weights))
    out = tmp_path / 'eval.json'
    result = _run('launch.evaluate', '--network', 'multilevel', '--concepts', 'learned', '--episodes', '2',
                  '--seed', '45', '--json', str(out), '--no-progress', env=env)
    failed = {f['episode']: f for f in json.loads(out.read_text())['failed_episodes']}
    # Episode 0 reaches the learned Lift, whose outcome moves with the machine: only episode 1 is checked.
    assert 1 in failed, failed
    episode = failed[1]
    assert (episode['outcome'], episode['cause']) == ('no_valid_child', 'no control concept failed')
    assert [e[:2] for e in episode['ended']] == [['staging_1', 'success'], ['grasp_and_stack', 'no_valid_child']]
    # What each child met.
    assert episode['ended'][-1][3].startswith('staging_1: already at its goal; grasp: no child may start; ')
    assert f'1 ({episode["cause"]})' in result.stdout
    recording = tmp_path / 'failed.rrd'
    replay = _run('launch.record', '--network', 'multilevel', '--concepts', 'learned', '--seed', '45',
                  '--episode', '1', '--out', str(recording), env=env)
    assert f'episode 1: {episode["outcome"]} in {episode["env_steps"]} steps' in replay.stdout
    assert recording.stat().st_size > 10_000


def test_a_failure_is_put_on_the_concept_that_failed_before_one_the_time_limit_cut_short():
    own = hierarchy.Termination(98, 'stack', Outcome.PRISM_TOO_FAR_FROM_CUBE, 18)
    cut = hierarchy.Termination(150, 'orient', Outcome.TIME_LIMIT, 30, episode_end=True)
    root = hierarchy.Termination(150, 'grasp_and_stack', Outcome.TIME_LIMIT, 150)
    selectors = {'grasp_and_stack'}
    assert evaluation.failure_cause([own, cut, root], selectors) == 'stack: prism_too_far_from_cube'
    assert evaluation.failure_cause([cut, root], selectors) == "orient: the episode's time_limit"
    assert evaluation.failure_cause([root], selectors) == 'no control concept failed'


def test_record_refuses_a_negative_episode(tmp_path):
    result = subprocess.run(_command('launch.record', '--episode', '-1', '--out', str(tmp_path / 'x.rrd')),
                            cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 2
    assert 'argument --episode: must be 0 or more, got -1' in result.stderr


def test_handoffs_compares_network_and_task_starts(tmp_path):
    out = tmp_path / 'handoffs.json'
    starts = tmp_path / 'starts.npz'
    result = _run('launch.handoffs', '--concept', 'stack', '--concepts', 'scripted', '--episodes', '2',
                  '--task-episodes', '3', '--seed', '0', '--set', 'start_tilt=0.0', '--json', str(out),
                  '--save-starts', str(starts))
    assert 'stack task (3 starts)' in result.stdout
    summary = json.loads(out.read_text())
    from tasks.shared import recorded_starts  # pylint: disable=g-import-not-at-top
    recorded = recorded_starts.RecordedStarts(str(starts))
    assert len(recorded) >= summary['activations'] > 0  # One state per activation begun.
    assert f'wrote {len(recorded)} stack start states' in result.stdout
    assert recorded.commands[0].startswith('python -m launch.handoffs --concept stack --concepts scripted')
    assert summary['task_overrides'] == {'start_tilt': 0.0} and summary['grip'] == 'moderate'
    assert summary['root_policy'] == summary['grasp_policy'] == 'rule'
    assert summary['activations'] == sum(summary['activation_endings'].values())
    assert summary['activations'] >= summary['network_successes']  # Every success stacked once at least.
    assert max(summary['task']['hand_tilt_deg']) < 0.1  # Untilted: the hand points straight down.
    assert set(summary['task']) == set(summary['network_succeeded'] or summary['network_failed'])


def test_handoffs_saves_states_at_a_step_of_the_activations_still_running_then(tmp_path):
    starts = tmp_path / 'slow.npz'
    result = _run('launch.handoffs', '--concept', 'stack', '--concepts', 'scripted', '--episodes', '3',
                  '--task-episodes', '1', '--seed', '0', '--json', str(tmp_path / 'h.json'),
                  '--save-starts', str(starts), '--save-at-step', '12')
    summary = json.loads((tmp_path / 'h.json').read_text())
    from tasks.shared import recorded_starts  # pylint: disable=g-import-not-at-top
    recorded = recorded_starts.RecordedStarts(str(starts))
    assert 0 < len(recorded) <= summary['activations']
    assert f'wrote {len(recorded)} stack at step 12 of its activations' in result.stdout
    assert '--save-at-step 12' in recorded.commands[0]
    refused = subprocess.run(_command('launch.handoffs', '--concept', 'stack', '--concepts', 'scripted',
                                      '--save-at-step', '12'), cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert refused.returncode == 2 and '--save-at-step says when --save-starts saves the states' in refused.stderr


def test_handoffs_of_a_classical_concept_split_its_activations_by_how_they_ended(tmp_path):
    out = tmp_path / 'staging_2.json'
    result = _run('launch.handoffs', '--concept', 'staging_2', '--concepts', 'scripted', '--episodes', '2',
                  '--seed', '0', '--json', str(out))
    summary = json.loads(out.read_text())
    assert summary['task_starts'] == 0 and 'staging_2 task' not in result.stdout  # It has no task.
    assert summary['activations'] == summary['succeeded_starts'] + summary['failed_starts'] > 0
    assert 'prism_in_pinch_z' in summary['network_succeeded']
    refused = subprocess.run(_command('launch.handoffs', '--concept', 'staging_2', '--set', 'step_limit=9'),
                             cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert refused.returncode != 0 and 'staging_2 is classical and has no task' in refused.stderr


def test_handoffs_names_what_is_not_a_control_concept():
    from cnrl_suite import handoffs  # pylint: disable=g-import-not-at-top
    with pytest.raises(ValueError, match="'grasp' is not a control concept of the network"):
        handoffs.network_starts('grasp', library.build('multilevel', 'scripted'), episodes=1, seed=0)


def test_handoffs_rejects_unknown_config_fields():
    result = subprocess.run(_command('launch.handoffs', '--concept', 'orient', '--network', 'multilevel',
                                     '--concepts', 'scripted', '--set', 'nope=1'), cwd=_REPO,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode != 0
    assert "unknown OrientConfig fields ['nope']" in result.stderr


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
    split = first['time_split']  # Where the wall time went, as shares that add up to it.
    assert set(split) == {'environment', 'concepts', 'dqn', 'evaluation', 'loop'}
    assert all(0 < share < 1 for share in split.values()) and sum(split.values()) == pytest.approx(1.0)
    # Trained and evaluated the paper's way, without masks; a choice outside a region is penalized.
    assert (first['invalid_child'], first['eval_invalid_child']) == ('noop', 'noop')
    assert first['invalid_choice_penalty'] == 0.1 and first['regions'] == 'deployment'
    assert (out / 'metrics.csv').exists() and (out / 'learning_curve.png').exists()
    resumed = _run(*args, '--max-env-steps', '800')
    assert 'resuming from' in resumed.stdout
    second = json.loads((out / 'result.json').read_text())
    assert second['env_steps'] >= 800
    assert second['episodes'] > first['episodes']
    assert (second['eval_every'], second['eval_episodes']) == (2, 1)
    # Where the evaluations come decides the first at 95%: a resume may not change them.
    other = subprocess.run(_command(*args[:-5], '--eval-every', '3', '--eval-episodes', '1', '--no-progress',
                                    '--max-env-steps', '1200'),
                           cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert other.returncode != 0 and 'eval_every' in other.stderr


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
    # The checkpoint holds the run's progress; progress.json, its copy, is written after it, so a kill
    # between the two writes leaves the copy one evaluation (here one episode) behind.
    killed_at = checkpointing.run_state(str(out / 'dqn.npz'))['episodes']
    copied = json.loads((out / 'progress.json').read_text())['episodes']
    assert killed_at >= 2 and copied in (killed_at - 1, killed_at)
    args[args.index('100000')] = '1'
    resumed = subprocess.run(args, cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    assert f'resuming from {out / "dqn.npz"}: {killed_at} episodes' in resumed.stdout


def test_grasp_selector_then_root_over_it_as_the_paper_trained_them(tmp_path):
    grasp, root = tmp_path / 'grasp', tmp_path / 'root'
    common = ('--network', 'multilevel', '--concepts', 'scripted', '--seed', '0', '--eval-every', '2',
              '--eval-episodes', '2', '--max-env-steps', '300', '--no-progress')
    _run('launch.train_selector', *common, '--selector', 'grasp', '--dqn', 'learning_starts=5',
         '--out', str(grasp))
    trained = json.loads((grasp / 'result.json').read_text())
    assert trained['selector'] == 'grasp'
    assert trained['dqn_overrides'] == {'learning_starts': 5}
    assert trained['dqn_config']['learning_starts'] == 5
    # Decisions happen only between the children's runs, each of which takes environment steps.
    assert 0 < trained['decisions'] < trained['env_steps']
    evaluations = json.loads((grasp / 'progress.json').read_text())['evaluations']
    assert all('task_success_rate' in e for e in evaluations)
    _run('launch.train_selector', *common, '--grasp-checkpoint', str(grasp / 'dqn.npz'), '--out', str(root))
    settings = json.loads((root / 'progress.json').read_text())['settings']
    assert settings['grasp_checkpoint'] == str(grasp / 'dqn.npz')
    out = tmp_path / 'eval.json'
    _run('launch.evaluate', '--network', 'multilevel', '--concepts', 'scripted', '--episodes', '2',
         '--selector-checkpoint', str(root / 'dqn.npz'), '--grasp-checkpoint', str(grasp / 'dqn.npz'),
         '--json', str(out), '--no-progress')
    summary = json.loads(out.read_text())
    assert summary['grasp_policy'] == str(grasp / 'dqn.npz')
    assert summary['decisions']['grasp'] >= 2
    swapped = subprocess.run(_command('launch.evaluate', '--concepts', 'scripted', '--episodes', '1',
                                      '--grasp-checkpoint', str(root / 'dqn.npz'), '--no-progress'),
                             cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert swapped.returncode != 0
    assert 'feature_size is 11, this agent has 13' in swapped.stderr  # The root's 11 features, Grasp's 13.


def test_selector_checkpoints_are_checked_against_the_selector():
    result = subprocess.run(_command('launch.train_selector', '--network', 'flat', '--selector', 'grasp',
                                     '--out', 'unused'), cwd=_REPO, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode != 0
    assert "the flat network has no selector 'grasp'; its selectors are grasp_and_stack" in result.stderr
    result = subprocess.run(_command('launch.train_selector', '--dqn', 'learning_start=5', '--out', 'unused'),
                            cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode != 0
    assert "unknown DQNConfig fields ['learning_start']" in result.stderr


def test_main_job_trains_both_selectors_and_says_where_its_outputs_are(tmp_path):
    out = tmp_path / 'outputs'
    result = _run('launch.main', '--out', str(out), '--concepts', 'scripted', '--max-env-steps', '300',
                  '--bench-steps', '50')
    grasp = json.loads((out / 'grasp_selector' / 'result.json').read_text())
    root = json.loads((out / 'selector' / 'result.json').read_text())
    assert grasp['selector'] == 'grasp' and grasp['dqn_overrides']['learning_starts'] == 100
    assert root['selector'] == 'grasp_and_stack'
    assert root['dqn_overrides'] == {'learning_starts': 100, 'epsilon_decay_steps': 500,
                                     'target_update_period': 100, 'gradient_steps': 4}
    assert (root['eval_every'], root['eval_episodes']) == (50, 10)  # The paper's evaluations.
    assert root['grasp_checkpoint'] == str(out / 'grasp_selector' / 'dqn.npz')
    evaluation = json.loads((out / 'evaluation.json').read_text())
    assert evaluation['episodes'] == 100 and evaluation['grasp_policy'].endswith('dqn.npz')
    for name in ('episode.rrd', 'episode.mp4', 'bench_env.json', 'selector/learning_curve.png'):
        assert (out / name).exists(), name
        assert str(out / name) in result.stdout, name
    assert 'ERROR' not in result.stderr and 'Warning' not in result.stderr, result.stderr


def test_handoffs_names_a_missing_selector_checkpoint(tmp_path):
    missing = str(tmp_path / 'dqn.npz')
    result = subprocess.run(_command('launch.handoffs', '--concept', 'stack', '--concepts', 'scripted',
                                     '--episodes', '1', '--selector-checkpoint', missing), cwd=_REPO,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 2
    assert f"argument --selector-checkpoint: no file '{missing}'" in result.stderr
    assert 'Traceback' not in result.stderr


def test_a_root_trained_with_release_and_restack_deploys_only_in_a_network_with_them(tmp_path):
    out = tmp_path / 'selector'
    _run('launch.train_selector', '--network', 'multilevel', '--concepts', 'scripted', '--seed', '0', '--out',
         str(out), '--eval-every', '2', '--eval-episodes', '1', '--no-progress', '--max-env-steps', '200',
         '--recovery')
    assert json.loads((out / 'result.json').read_text())['recovery'] is True
    checkpoint = str(out / 'dqn.npz')
    summary = tmp_path / 'eval.json'
    _run('launch.evaluate', '--concepts', 'scripted', '--episodes', '1', '--seed', '0', '--no-progress',
         '--recovery', '--selector-checkpoint', checkpoint, '--json', str(summary))
    assert json.loads(summary.read_text())['recovery'] is True
    without = subprocess.run(_command('launch.evaluate', '--concepts', 'scripted', '--episodes', '1',
                                      '--selector-checkpoint', checkpoint),
                             cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert without.returncode == 2
    assert 'a root trained with Release and Restack (train_selector --recovery) runs only in a network with ' \
           'them: add --recovery' in without.stderr


def test_bench_selector_reports_training_against_random_choices(tmp_path):
    out = tmp_path / 'bench.json'
    result = _run('launch.bench_selector', '--concepts', 'scripted', '--env-steps', '300', '--rounds', '2',
                  '--eval-every', '2', '--eval-episodes', '1', '--json', str(out))
    figures = json.loads(out.read_text())
    assert len(figures['round_ratios']) == 2 and all(r > 0 for r in figures['round_ratios'])
    assert figures['training_to_random'] == statistics.median(figures['round_ratios'])
    # Figures are reported, never judged: only that the evaluations' time was taken out.
    assert figures['samples_per_second'] > figures['samples_per_second_with_evaluations'] > 0
    assert set(figures['time_split']) == {'environment', 'concepts', 'dqn', 'evaluation', 'loop'}
    assert figures['config']['max_env_steps'] == 300 and figures['config']['eval_episodes'] == 1
    assert 'training / random choices: ' in result.stdout
