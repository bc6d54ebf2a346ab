"""launch.baselines --agent: each Stable-Baselines3 baseline end to end on a tiny budget, resumed, and its
refusals."""

import json
import types

import pytest

pytest.importorskip('stable_baselines3')
pytest.importorskip('sb3_contrib')

from agents import checkpointing  # pylint: disable=wrong-import-position
from cnrl_suite import library  # pylint: disable=wrong-import-position
from cnrl_suite import sb3_baselines  # pylint: disable=wrong-import-position
from launch import baselines  # pylint: disable=wrong-import-position

_OUTPUTS = ('checkpoint.npz', 'model.zip', 'progress.json', 'evaluations.csv', 'learning_curve.png', 'result.json')


@pytest.mark.parametrize('agent', ['ppo', 'sac', 'trpo'])
def test_each_control_baseline_trains_evaluates_and_writes_its_outputs(agent, tmp_path):
    out = tmp_path / agent
    result = baselines.main(['--agent', agent, '--task', 'orient', '--steps', '300', '--eval-every', '150',
                             '--eval-episodes', '1', '--seed', '2', '--out', str(out)])
    for name in _OUTPUTS:
        assert (out / name).exists(), name
    progress = json.loads((out / 'progress.json').read_text())
    assert [e['env_steps'] for e in progress['evaluations']] == [0, 150, 300]  # The untrained policy first.
    assert result['env_steps'] == 300 and result['settings']['agent'] == agent
    assert 0.0 <= result['final_success_rate'] <= 1.0 and result['wall_seconds'] > 0


def test_a_baseline_resumes_from_its_checkpoint_and_refuses_other_settings(tmp_path, capsys):
    out = tmp_path / 'ppo'
    flags = ['--agent', 'ppo', '--task', 'lift', '--eval-every', '128', '--eval-episodes', '1', '--out', str(out)]
    baselines.main(flags + ['--steps', '256'])
    resumed = baselines.main(flags + ['--steps', '512'])
    assert 'resuming from' in capsys.readouterr().out
    assert resumed['env_steps'] == 512 and len(resumed['commands']) == 2
    progress = json.loads((out / 'progress.json').read_text())
    assert [e['env_steps'] for e in progress['evaluations']] == [0, 128, 256, 384, 512]
    with pytest.raises(SystemExit):
        baselines.main(flags + ['--steps', '512', '--seed', '9'])
    assert 'holds a run with' in capsys.readouterr().err


def test_an_off_policy_checkpoint_holds_its_replay_buffer_and_progress_in_one_file(tmp_path):
    out = tmp_path / 'sac'
    baselines.main(['--agent', 'sac', '--task', 'orient', '--steps', '200', '--eval-every', '200',
                    '--eval-episodes', '1', '--out', str(out)])
    checkpoint = str(out / sb3_baselines.CHECKPOINT_FILE)
    assert checkpointing.run_state(checkpoint)['env_steps'] == 200
    environment = sb3_baselines.make_environment(sb3_baselines.BaselineConfig('sac', 'orient', steps=200), 0)
    model = sb3_baselines._Checkpoint.load(checkpoint, 'sac', environment)  # pylint: disable=protected-access
    # The step that meets the budget stops the library's collection before it stores that transition.
    assert model.num_timesteps == 200 and model.replay_buffer.size() == 199
    assert sorted(p.name for p in out.iterdir() if p.name.endswith('.pkl')) == []  # Nothing beside it.


def test_a_folder_it_cannot_resume_is_refused(tmp_path, capsys):
    flags = ['--agent', 'ppo', '--task', 'orient', '--steps', '64', '--eval-episodes', '1']
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'model.zip').write_bytes(b'')
    (tmp_path / 'file').write_text('')
    for out, message in ((tmp_path / 'old', 'without its checkpoint.npz'), (tmp_path / 'file', 'is a file')):
        with pytest.raises(SystemExit):
            baselines.main(flags + ['--out', str(out)])
        assert message in capsys.readouterr().err


@pytest.mark.parametrize('agent, variant', [('dqn', 'noop'), ('maskable_ppo', 'mask')])
def test_each_selector_baseline_counts_environment_steps_and_is_evaluated_in_the_network(agent, variant, tmp_path):
    out = tmp_path / agent
    result = baselines.main(['--agent', agent, '--selector', 'root', '--steps', '400', '--eval-every', '400',
                             '--eval-episodes', '1', '--out', str(out)])
    assert result['env_steps'] >= 400 and result['decisions'] < result['env_steps']  # A child runs many steps.
    assert result['settings']['eval_invalid_child'] == variant  # The variant it trained in.
    evaluation = json.loads((out / 'progress.json').read_text())['evaluations'][-1]
    assert {'success_rate', 'task_success_rate'} <= evaluation.keys()


@pytest.mark.parametrize('agent, target, variant, variants', [
    ('dqn', library.ROOT, None, {library.ROOT: 'noop', library.GRASP: 'mask'}),
    ('maskable_ppo', library.ROOT, None, {library.ROOT: 'mask', library.GRASP: 'mask'}),
    ('maskable_ppo', library.GRASP, 'noop', {library.ROOT: 'mask', library.GRASP: 'noop'}),
])
def test_only_the_learning_selector_is_evaluated_in_its_variant(agent, target, variant, variants):
    config = sb3_baselines.BaselineConfig(agent, target, steps=10, eval_invalid_child=variant)
    children = library.MULTILEVEL_CHILDREN if target == library.ROOT else library.GRASP_CHILDREN
    model = types.SimpleNamespace(action_space=types.SimpleNamespace(n=len(children)))
    network = sb3_baselines.selector_network(config, model)
    assert {name: network[name].invalid_child for name in variants} == variants


@pytest.mark.parametrize('flags, message', [
    (['--agent', 'ppo', '--selector', 'root', '--steps', '10'], 'ppo learns a control concept'),
    (['--agent', 'dqn', '--task', 'lift', '--steps', '10'], 'dqn learns a selector of the two-level network'),
    (['--agent', 'sac', '--task', 'lift', '--selector', 'root', '--steps', '10'], '--agent needs --steps, --out'),
    (['--agent', 'sac', '--task', 'lift'], '--agent needs --steps, --out and one of'),
    (['--agent', 'ppo', '--task', 'lift', '--steps', '10', '--eval-invalid-child', 'mask'],
     "`eval_invalid_child` is a selector's evaluation variant"),
])
def test_bad_combinations_are_refused_before_any_work(flags, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        baselines.main(flags + ['--out', str(tmp_path / 'x')])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()
