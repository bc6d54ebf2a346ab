"""`launch.reproduce --smoke`: every stage end to end, killed and resumed; and its refusals."""

import json
import os
import signal
import subprocess
import sys
import time
import types

import pytest

from cnrl_suite import recipes
from cnrl_suite import reproduce
from launch import reproduce as reproduce_launcher

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _state(out):
    path = out / reproduce.STATE_FILE
    return json.loads(path.read_text()) if path.exists() else {'stages': {}}


def test_a_smoke_run_killed_in_a_stage_resumes_and_skips_the_finished_ones(tmp_path):
    out = tmp_path / 'reproduce'
    command = [sys.executable, '-m', 'launch.reproduce', '--out', str(out), '--seed', '3', '--smoke',
               '--workers', '2']
    env = dict(os.environ, MUJOCO_GL=os.environ.get('MUJOCO_GL', 'egl'))
    process = subprocess.Popen(command, cwd=_REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not (out / 'runs' / 'lift' / 'trpo.npz').exists():  # Killed once Lift has checkpointed.
        assert process.poll() is None and time.monotonic() < deadline, 'the run ended before Lift checkpointed'
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    killed = _state(out)
    assert 'orient' in killed['stages'] and 'report' not in killed['stages']
    orient_checkpoint = (out / 'runs' / 'orient' / 'trpo.npz').stat().st_mtime_ns

    resumed = subprocess.run(command, cwd=_REPO, env=env, check=True, capture_output=True, text=True,
                             timeout=600)
    for number, stage in enumerate(reproduce.STAGES, start=1):
        skipped = f'[{number}/{len(reproduce.STAGES)}] {stage}: finished earlier, skipped' in resumed.stdout
        assert skipped == (stage in killed['stages']), stage
    if 'lift' not in killed['stages']:
        assert 'resuming from' in resumed.stdout  # Lift went on from its checkpoint.
    state = _state(out)
    assert list(state['stages']) == list(reproduce.STAGES)
    for concept in ('orient', 'lift', 'stack'):  # A tiny run never ships at the target: trained thrice.
        record = state['stages'][concept]
        attempts = [f'runs/{concept}', f'runs/{concept}-attempt-2', f'runs/{concept}-attempt-3']
        assert [a['run'] for a in record['attempts']] == attempts
        assert all((out / run / 'trpo.npz').exists() for run in attempts)
        rates = [a['shipped_success_rate'] for a in record['attempts'][:2]]
        better = attempts[rates.index(max(rates))]
        assert [a['init_from'] for a in record['attempts']] == [None, None, f'{better}/trpo.npz']
    for stage, record in killed['stages'].items():
        assert state['stages'][stage] == record  # Never run again.
    assert (out / 'runs' / 'orient' / 'trpo.npz').stat().st_mtime_ns == orient_checkpoint
    for name in ('report.md', 'concepts.png', 'selectors.png', 'episode.rrd', 'episode.mp4',
                 'evaluation_with_masks.json', 'evaluation_without_masks.json', 'weights/stack.npz'):
        assert (out / name).exists(), name
    report = (out / 'report.md').read_text()
    assert '| orient | 2,048 samples (attempt 1 of 3; 6,144 in all) |' in report and 'raw MuJoCo ceiling' in report
    provenance = json.loads((out / 'weights' / 'lift.json').read_text())
    clone = provenance
    for stage in ('lift_centring', 'lift_in_network'):  # Each kept step's Lift went on from the one before.
        if state['stages'][stage]['kept']:
            clone = clone['init_from_provenance']
    assert clone['commands'][0].startswith('launch.reproduce stage lift_clone')
    assert clone['settings']['trpo_overrides'] == dict(recipes.LIFT.trpo_overrides)  # The Lift recipe's.
    assert clone['overrides'] == dict(recipes.LIFT.task_overrides)
    assert '| lift_in_network | 2,048 samples |' in report and ' of 2 hand-offs |' in report
    assert '| lift_centring | 2,048 samples |' in report
    centring = json.loads((out / 'runs' / 'lift_centring' / 'in_network.json').read_text())
    assert centring['settings']['task_changes'] == recipes.LIFT_CENTRING.task_changes
    stack, fine_tune = state['stages']['stack'], state['stages']['stack_fine_tune']
    assert (fine_tune['run'], fine_tune['init_from']) == ('runs/stack_fine_tune', f'{stack["run"]}/trpo.npz')
    assert fine_tune['seed'] == reproduce.Pipeline('unused', seed=3).stage_seed('stack_fine_tune')
    assert fine_tune['shipped_success_rate_before'] == stack['shipped_success_rate']
    assert '| stack_fine_tune | 2,048 samples on |' in report
    shipped_stack = json.loads((out / 'weights' / 'stack.json').read_text())
    if fine_tune['kept']:  # The fine-tuned Stack, with the run it went on from.
        assert shipped_stack['init_from_provenance']['checkpoint'] == f'trpo.npz of {out / stack["run"]}'
    else:
        assert shipped_stack['checkpoint'] == f'last (trpo.npz of {out / stack["run"]})'
    again = subprocess.run(command, cwd=_REPO, env=env, check=True, capture_output=True, text=True, timeout=600)
    assert again.stdout.count('finished earlier, skipped') == len(reproduce.STAGES)


def test_every_stage_has_its_own_seed_number():
    assert sorted(reproduce.SEED_NUMBERS) == sorted(reproduce.STAGES) == sorted(reproduce.NEEDS)
    assert len(set(reproduce.SEED_NUMBERS.values())) == len(reproduce.STAGES)
    pipeline = reproduce.Pipeline('unused', seed=0)
    assert len({pipeline.stage_seed(stage) for stage in reproduce.STAGES}) == len(reproduce.STAGES)


@pytest.mark.parametrize('argv, message', [
    (['--stages', 'stack'], "stage 'stack' needs ['stack_handoffs'] first"),
    (['--stages', 'orient,pour'], "unknown stages ['pour']"),
])
def test_refuses_stages_it_cannot_run(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        reproduce_launcher.main(['--out', str(tmp_path / 'run'), '--smoke', *argv])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'run').exists()


def test_refuses_a_folder_of_a_run_with_other_settings(tmp_path, capsys):
    (tmp_path / 'run').mkdir()
    (tmp_path / 'run' / reproduce.STATE_FILE).write_text(json.dumps(
        {'settings': {'seed': 1, 'workers': None, 'budget': 'smoke'}, 'stages': {}}))
    with pytest.raises(SystemExit):
        reproduce_launcher.main(['--out', str(tmp_path / 'run'), '--smoke', '--seed', '2'])
    assert 'holds a pipeline run with other settings' in capsys.readouterr().err


@pytest.mark.parametrize('rates, kept, shipped_again, started_from', [
    ((0.97,), 1, [], [None]),  # At the target: trained once.
    # Short of it, then at it at another seed: the second attempt's weights are the last shipped.
    ((0.31, 0.99), 2, [], [None, None]),
    # Short twice: the third trains on from the better of the two, and makes it.
    ((0.31, 0.94, 0.99), 3, [], [None, None, 'runs/orient-attempt-2/trpo.npz']),
    ((0.60, 0.40, 0.50), 1, ['runs/orient'], [None, None, 'runs/orient/trpo.npz']),  # The first shipped again.
    ((0.50, 0.50, 0.50), 1, ['runs/orient'], [None, None, 'runs/orient/trpo.npz']),  # Equals: the first.
    ((0.40, 0.60, 0.50), 2, ['runs/orient-attempt-2'], [None, None, 'runs/orient-attempt-2/trpo.npz']),
])
def test_a_concept_short_of_the_target_is_trained_again_then_on_and_the_best_attempt_kept(
        tmp_path, monkeypatch, rates, kept, shipped_again, started_from):
    pipeline = reproduce.Pipeline(str(tmp_path), seed=0, budget=reproduce.FULL)
    rate = iter(rates)
    runs_of = ['runs/orient', 'runs/orient-attempt-2', 'runs/orient-attempt-3']
    init_froms = []

    def attempt(recipe, recorded, k, init_from):
        init_froms.append(init_from)
        return dict(run=runs_of[k], shipped_success_rate=next(rate), env_steps=1000 + k)

    shipped = []
    monkeypatch.setattr(pipeline, '_concept_attempt', attempt)
    monkeypatch.setattr(pipeline, '_ship', lambda recipe, run: shipped.append(run))
    record = pipeline._concept(recipes.ORIENT)
    assert [a['run'] for a in record['attempts']] == runs_of[:len(rates)]
    assert record['attempt'] == kept and record['run'] == runs_of[kept - 1]
    assert record['shipped_success_rate'] == rates[kept - 1] and record['env_steps'] == 1000 + kept - 1
    assert shipped == shipped_again
    assert init_froms == started_from


@pytest.mark.parametrize('before, after, kept', [(0.99, 0.99, True), (0.99, 1.0, True), (0.99, 0.98, False)])
def test_the_fine_tuned_stack_is_kept_unless_it_does_worse_in_its_task(tmp_path, monkeypatch, before, after, kept):
    pipeline = reproduce.Pipeline(str(tmp_path), seed=0, budget=reproduce.FULL)
    pipeline.state['stages'].update(stack_handoffs=dict(starts=10),
                                    stack=dict(run='runs/stack-attempt-2', shipped_success_rate=before))
    trained, shipped = [], []

    def train(recipe, recorded, run, seed, steps, init_from, stage):
        trained.append((recipe, recorded, run, seed, steps, init_from, stage))
        return dict(run=run, shipped_success_rate=after)

    monkeypatch.setattr(pipeline, '_train_concept', train)
    monkeypatch.setattr(pipeline, '_ship', lambda recipe, run: shipped.append(run))
    record = pipeline._stack_fine_tune()
    assert trained == [(recipes.STACK, pipeline.handoffs_path, 'runs/stack_fine_tune',
                        pipeline.stage_seed('stack_fine_tune'), recipes.STACK_FINE_TUNE.steps,
                        'runs/stack-attempt-2/trpo.npz', 'stack_fine_tune')]
    assert record == dict(run='runs/stack_fine_tune', shipped_success_rate=after, kept=kept,
                          shipped_success_rate_before=before)
    assert shipped == ([] if kept else ['runs/stack-attempt-2'])  # The Stack before it, shipped again.


@pytest.mark.parametrize('field', ['concept_attempts', 'fresh_attempts'])
def test_a_budget_needs_at_least_one_attempt_and_one_from_nothing(field):
    with pytest.raises(ValueError, match='concept_attempts and fresh_attempts of 1 or more, got'):
        reproduce.Budget('bad', **{field: 0})


def test_later_attempts_train_at_seeds_and_in_folders_of_their_own(tmp_path, monkeypatch):
    pipeline = reproduce.Pipeline(str(tmp_path), seed=0, budget=reproduce.FULL)
    trained = []

    def train_concept(config, trpo, out_dir, seed, **kwargs):
        trained.append((out_dir, seed, config.steps, config.init_from))
        return types.SimpleNamespace(env_steps=config.steps, env_steps_to_95=None, final_success_rate=0.0,
                                     agent_share_of_wall_time=0.1)

    monkeypatch.setattr(reproduce.training, 'train_concept', train_concept)
    monkeypatch.setattr(pipeline, '_ship', lambda recipe, run: dict(evaluation=dict(success_rate=0.3, episodes=100)))
    record = pipeline._concept(recipes.ORIENT)
    steps = recipes.ORIENT.steps
    assert trained == [(str(tmp_path / 'runs' / 'orient'), pipeline.stage_seed('orient'), steps, None),
                       (str(tmp_path / 'runs' / 'orient-attempt-2'), pipeline.stage_seed('orient', 2, 1), steps, None),
                       (str(tmp_path / 'runs' / 'orient-attempt-3'), pipeline.stage_seed('orient', 2, 2), steps,
                        str(tmp_path / 'runs' / 'orient' / 'trpo.npz'))]  # Equals: on from the first.
    seeds = [seed for _, seed, _, _ in trained]
    assert len(set(seeds + [pipeline.stage_seed('orient', 1)])) == 4  # The shipping evaluation's too.
    assert [a['seed'] for a in record['attempts']] == seeds
    assert [a['init_from'] for a in record['attempts']] == [None, None, 'runs/orient/trpo.npz']
