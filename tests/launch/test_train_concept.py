"""End-to-end smoke run of train_concept on a tiny budget, with process workers and a resume."""

import json
import os
import subprocess
import sys

import pytest

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(*args, check=True):
    return subprocess.run([sys.executable, '-m', 'launch.train_concept', *args], cwd=_REPO, check=check,
                          capture_output=True, text=True, timeout=600)


def test_train_concept_runs_checkpoints_and_resumes(tmp_path):
    out = tmp_path / 'lift'
    args = ('--concept', 'lift', '--seed', '0', '--out', str(out), '--eval-every', '1',
            '--eval-episodes', '1', '--workers', '2', '--no-progress', '--set', 'alpha_h=1.0',
            '--replay-failed-starts', '0.3')
    first = _run(*args, '--steps', '2048')
    assert 'agent share of wall time' in first.stdout
    for name in ('trpo.npz', 'best.npz', 'metrics.csv', 'evaluations.csv', 'learning_curve.png',
                 'result.json'):
        assert (out / name).exists(), name
    assert json.loads((out / 'result.json').read_text())['env_steps'] == 2048
    resumed = _run(*args, '--steps', '3072')
    assert 'resuming from' in resumed.stdout and '2048 steps, 2 updates' in resumed.stdout
    result = json.loads((out / 'result.json').read_text())
    assert result['env_steps'] == 3072 and result['overrides'] == {'alpha_h': 1.0}
    assert result['replay_failed_starts'] == 0.3
    assert len(result['commands']) == 2 and '--set alpha_h=1.0' in result['commands'][0]

    # Shipping it: weights and provenance, whose overrides a concept network reads back.
    dest = tmp_path / 'weights'
    shipped = subprocess.run([sys.executable, '-m', 'launch.ship_weights', '--run', str(out), '--episodes',
                              '2', '--dest', str(dest)], cwd=_REPO, check=True, capture_output=True,
                             text=True, timeout=600)
    assert 'of 2 episodes succeeded' in shipped.stdout
    provenance = json.loads((dest / 'lift.json').read_text())
    assert provenance['trained_env_steps'] == 3072 and provenance['commands'] == result['commands']
    assert "--set alpha_h=1.0" in provenance['evaluation']['command']
    assert (dest / 'lift.npz').read_bytes() == (out / 'trpo.npz').read_bytes()
    from cnrl_suite import learned  # pylint: disable=g-import-not-at-top
    assert learned.trained_overrides(str(dest), 'lift') == {'alpha_h': 1.0}

    # And plotting it over seeds (one seed here).
    plot = tmp_path / 'lift.png'
    plotted = subprocess.run([sys.executable, '-m', 'launch.plot_concepts', '--runs', str(out), '--out',
                              str(plot)], cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    assert 'wrote' in plotted.stdout and '(1 runs)' in plotted.stdout and plot.stat().st_size > 0
    assert f'{out}: ' in plotted.stdout and 'over the 1 evaluation from 2,150' in plotted.stdout


def _refusal(capsys, *args) -> str:
    """What `train_concept` says on refusing `args` before any work (exit status 2), in this process."""
    from launch import train_concept  # pylint: disable=g-import-not-at-top
    with pytest.raises(SystemExit) as exit_info:
        train_concept.main(list(args))
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def test_train_concept_rejects_unknown_concepts(tmp_path, capsys):
    assert "invalid choice: 'pour'" in _refusal(capsys, '--concept', 'pour', '--steps', '10', '--out', str(tmp_path))


def test_train_concept_rejects_unknown_config_fields(tmp_path, capsys):
    flags = ('--concept', 'lift', '--steps', '10', '--out', str(tmp_path))
    assert "unknown LiftConfig fields ['alpha_hh']" in _refusal(capsys, *flags, '--set', 'alpha_hh=1')
    assert "--set takes KEY=VALUE, got 'alpha_h'" in _refusal(capsys, *flags, '--set', 'alpha_h')
    assert "unknown TRPOConfig fields ['max_kll']" in _refusal(capsys, *flags, '--trpo', 'max_kll=0.1')
    assert '`replay_failed_starts` must be in [0, 1), got 1.0' in _refusal(
        capsys, *flags, '--replay-failed-starts', '1.0')
    assert not os.path.exists(tmp_path / 'progress.json')  # Refused before any work.


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    out = tmp_path / 'stack'
    _run('--concept', 'stack', '--steps', '1024', '--out', str(out), '--eval-every', '1',
         '--eval-episodes', '1', '--workers', '0', '--no-progress')
    (out / 'trpo.npz').write_bytes(b'not a checkpoint')
    result = _run('--concept', 'stack', '--steps', '2048', '--out', str(out), '--workers', '0',
                  '--no-progress', check=False)
    assert result.returncode == 2 and 'Traceback' not in result.stderr  # A clear error, not a crash.
    assert 'trpo.npz' in result.stderr


def test_evaluate_concept_reports_the_shipped_stack(tmp_path):
    out = tmp_path / 'stack_eval.json'
    result = subprocess.run([sys.executable, '-m', 'launch.evaluate_concept', '--concept', 'stack',
                             '--checkpoint', 'assets/weights/stack.npz', '--episodes', '3', '--seed', '5',
                             '--json', str(out)], cwd=_REPO, check=True, capture_output=True, text=True,
                            timeout=600)
    assert 'of 3 episodes succeeded' in result.stdout
    summary = json.loads(out.read_text())
    with open(os.path.join(_REPO, 'assets', 'weights', 'stack.json')) as f:
        assert summary['trained_steps'] == json.load(f)['trained_env_steps'] == 500736  # Its last training's.
    assert sum(summary['outcomes'].values()) == 3


def test_init_from_fine_tunes_the_shipped_stack_on_recorded_starts(tmp_path):
    import numpy as np  # pylint: disable=g-import-not-at-top
    import tasks  # pylint: disable=g-import-not-at-top
    from agents.trpo import agent as trpo_agent  # pylint: disable=g-import-not-at-top
    from tasks.shared import recorded_starts  # pylint: disable=g-import-not-at-top
    env = tasks.load('stack', seed=0)
    env.reset()
    starts = tmp_path / 'starts.npz'
    np.savez(starts, **recorded_starts.to_arrays([recorded_starts.physics_state(env.physics)],
                                                 command='python -m launch.handoffs --seed 7'))
    out = tmp_path / 'stack-ft'
    result = _run('--concept', 'stack', '--steps', '1024', '--out', str(out), '--eval-every', '1',
                  '--eval-episodes', '1', '--workers', '0', '--no-progress',
                  '--init-from', 'assets/weights/stack.npz', '--set', f'recorded_starts={str(starts)!r}')
    assert 'fine-tuning from assets/weights/stack.npz' in result.stdout
    summary = json.loads((out / 'result.json').read_text())
    assert summary['env_steps'] == 1024 and summary['updates'] == 1  # The new training only.
    assert summary['init_from'] == 'assets/weights/stack.npz'
    shipped = trpo_agent.TRPO.checkpoint_config('assets/weights/stack.npz')
    assert summary['trpo_config']['hidden_sizes'] == list(shipped.hidden_sizes)

    # Shipping it keeps the chain: the base checkpoint's provenance and how the starts were recorded.
    dest = tmp_path / 'weights'
    subprocess.run([sys.executable, '-m', 'launch.ship_weights', '--run', str(out), '--episodes', '1',
                    '--dest', str(dest)], cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    provenance = json.loads((dest / 'stack.json').read_text())
    base = json.loads(open(os.path.join(_REPO, 'assets', 'weights', 'stack.json')).read())
    assert provenance['init_from_provenance'] == base
    assert provenance['recorded_starts_commands'] == ['python -m launch.handoffs --seed 7']
    assert provenance['recorded_starts_concept_weights'] == [{}]  # Recorded without concept weights.

    # Trained on from that run's own checkpoint: the chain goes through the run, then the shipped Stack.
    again = tmp_path / 'stack-ft-2'
    _run('--concept', 'stack', '--steps', '1024', '--out', str(again), '--eval-every', '1', '--eval-episodes', '1',
         '--workers', '0', '--no-progress', '--seed', '5', '--init-from', str(out / 'trpo.npz'),
         '--set', f'recorded_starts={str(starts)!r}')
    subprocess.run([sys.executable, '-m', 'launch.ship_weights', '--run', str(again), '--episodes', '1',
                    '--dest', str(dest)], cwd=_REPO, check=True, capture_output=True, text=True, timeout=600)
    chained = json.loads((dest / 'stack.json').read_text())
    run = chained['init_from_provenance']
    assert (chained['seed'], chained['init_from'], run['seed']) == (5, str(out / 'trpo.npz'), 0)
    assert run['commands'] == json.loads((out / 'progress.json').read_text())['commands']
    assert run['checkpoint'] == f'trpo.npz of {out}' and 'evaluation' not in run  # Not shipped itself.
    assert run['init_from_provenance'] == base and run['overrides'] == provenance['overrides']


def test_network_handoff_flags_reach_the_run_and_are_checked(capsys):
    from launch import train_concept  # pylint: disable=g-import-not-at-top
    args = train_concept._parser().parse_args([  # pylint: disable=protected-access
        '--concept', 'stack', '--steps', '1', '--out', 'runs/x', '--network-handoffs', '0.5',
        '--handoff-weights', 'assets/weights'])
    config, _ = train_concept._configs(args)  # pylint: disable=protected-access
    assert (config.network_handoffs, config.handoff_weights) == (0.5, 'assets/weights')
    assert config.handoffs().share == 0.5
    assert 'set network_handoffs as well' in _refusal(capsys, '--concept', 'stack', '--steps', '1', '--out',
                                                      'runs/never', '--handoff-weights', 'assets/weights')
    args = train_concept._parser().parse_args([  # pylint: disable=protected-access
        '--concept', 'lift', '--steps', '1', '--out', 'runs/x', '--network-handoffs', '1', '--successor-bonus', '25'])
    assert train_concept._configs(args)[0].successor_bonus == 25.0  # pylint: disable=protected-access
    args = train_concept._parser().parse_args([  # pylint: disable=protected-access
        '--concept', 'stack', '--steps', '1', '--out', 'runs/x', '--network-handoffs', '1',
        '--handoff-concepts', 'mixed'])
    assert train_concept._configs(args)[0].handoffs().concepts == 'mixed'  # pylint: disable=protected-access
    assert "'stack' has no successor" in _refusal(capsys, '--concept', 'stack', '--steps', '1', '--out', 'runs/never',
                                                  '--network-handoffs', '1', '--successor-bonus', '25')


def test_init_from_another_concept_is_refused(tmp_path):
    result = _run('--concept', 'lift', '--steps', '1024', '--out', str(tmp_path / 'x'), '--workers', '0',
                  '--no-progress', '--init-from', 'assets/weights/stack.npz', check=False)
    assert result.returncode != 0
    assert "checkpoint 'assets/weights/stack.npz'" in result.stderr and 'observation_size' in result.stderr


def test_progress_with_tuple_overrides_resumes(tmp_path):
    from agents import checkpointing  # pylint: disable=g-import-not-at-top
    from cnrl_suite.training import runs  # pylint: disable=g-import-not-at-top
    settings = dict(concept='stack', seed=0, overrides={'recorded_starts': ('a.npz', 'b.npz')})
    # A checkpoint saved before checkpoints held their run's progress: progress.json holds it.
    checkpointing.save(str(tmp_path / 'trpo.npz'), agent='trpo', config={}, arrays={})
    run = runs.ResumableRun(str(tmp_path), settings, 'trpo.npz')
    runs.write_json_atomically(run.progress_path, dict(settings=settings))
    stored = run.load()
    assert stored['settings']['overrides']['recorded_starts'] == ['a.npz', 'b.npz']
