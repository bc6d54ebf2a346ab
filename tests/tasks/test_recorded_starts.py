"""Recorded start states: a task restores them exactly, and bad files are refused by name."""

import numpy as np
import pytest

import tasks
from tasks.shared import recorded_starts


def _record(tmp_path, num_states=3, seed=0):
    """Physics states of `num_states` grasp_and_stack resets, saved as recorded starts."""
    env = tasks.load('grasp_and_stack', seed=seed)
    states = []
    for _ in range(num_states):
        env.reset()
        states.append(recorded_starts.physics_state(env.physics))
    path = tmp_path / 'starts.npz'
    np.savez(path, **recorded_starts.to_arrays(states))
    return str(path), states


@pytest.mark.parametrize('task', ['lift', 'stack'])
def test_a_task_restores_a_recorded_state_exactly(tmp_path, task):
    path, states = _record(tmp_path)
    env = tasks.load(task, seed=1, recorded_starts=path, recorded_start_share=1.0)
    recorded_qpos = {tuple(qpos) for qpos, _, _ in states}
    for _ in range(4):
        timestep = env.reset()
        assert tuple(env.physics.data.qpos) in recorded_qpos
        prism = env.task.world_state.prism_pos
        if task == 'stack':
            np.testing.assert_array_equal(timestep.observation['prism_pose'][:3], prism)
        else:  # Lift's cylinder is centred where the restored state put the prism.
            np.testing.assert_array_equal(env.task.context['prism_start_xy'], prism[:2])
            np.testing.assert_array_equal(timestep.observation['prism_xy_from_start'], np.zeros(2))
    assert env.task.context is not None  # The concept began from the restored state.


@pytest.mark.parametrize('task', ['lift', 'stack'])
def test_share_zero_keeps_the_parametric_starts(tmp_path, task):
    path, _ = _record(tmp_path, num_states=1)
    env = tasks.load(task, seed=3, recorded_starts=path, recorded_start_share=0.0)
    recorded = recorded_starts.RecordedStarts(path)
    for _ in range(2):
        env.reset()
        assert not np.any(np.all(recorded.qpos == env.physics.data.qpos, axis=1))


def test_a_missing_file_says_how_to_make_one(tmp_path):
    with pytest.raises(ValueError, match='launch.handoffs --save-starts'):
        tasks.load('stack', recorded_starts=str(tmp_path / 'nope.npz'))


def test_a_corrupt_file_is_named(tmp_path):
    path = tmp_path / 'torn.npz'
    path.write_bytes(b'not a zip')
    with pytest.raises(ValueError, match='corrupt or not an npz'):
        recorded_starts.RecordedStarts(str(path))


def test_an_npz_of_something_else_is_refused(tmp_path):
    path = tmp_path / 'weights.npz'
    np.savez(path, qpos=np.zeros((2, 3)))
    with pytest.raises(ValueError, match='not a recorded-starts file'):
        recorded_starts.RecordedStarts(str(path))


def test_states_of_another_model_are_refused(tmp_path):
    path = tmp_path / 'other.npz'
    np.savez(path, **recorded_starts.to_arrays([(np.zeros(4), np.zeros(3), np.zeros(0))]))
    with pytest.raises(ValueError, match='qpos of size 4, this model 23: they were recorded in another'):
        tasks.load('stack', seed=0, recorded_starts=str(path), recorded_start_share=1.0)


def test_non_finite_states_are_refused(tmp_path):
    path = tmp_path / 'nan.npz'
    np.savez(path, **recorded_starts.to_arrays([(np.full(4, np.nan), np.zeros(3), np.zeros(0))]))
    with pytest.raises(ValueError, match='hold qpos that is not finite floats'):
        recorded_starts.RecordedStarts(str(path))


def test_share_outside_the_unit_interval_is_refused():
    with pytest.raises(ValueError, match=r'`recorded_start_share` must be in \[0, 1\], got 1.5'):
        tasks.make_config('stack', recorded_start_share=1.5)
    with pytest.raises(ValueError, match=r'`recorded_start_share` must be in \[0, 1\], got -0.1'):
        tasks.make_config('lift', recorded_start_share=-0.1)


def test_several_files_are_one_pool(tmp_path):
    first, states = _record(tmp_path, num_states=2)
    (tmp_path / 'more').mkdir()
    second, more = _record(tmp_path / 'more', num_states=3, seed=5)
    pool = recorded_starts.RecordedStarts((first, second))
    assert len(pool) == 5 and len(pool.commands) == 2
    np.testing.assert_array_equal(pool.qpos, np.stack([q for q, _, _ in states + more]))
    env = tasks.load('stack', seed=2, recorded_starts=(first, second), recorded_start_share=1.0)
    env.reset()
    assert tuple(env.physics.data.qpos) in {tuple(q) for q, _, _ in states + more}


def test_files_of_different_worlds_are_refused(tmp_path):
    first, _ = _record(tmp_path, num_states=1)
    other = tmp_path / 'other.npz'
    np.savez(other, **recorded_starts.to_arrays([(np.zeros(4), np.zeros(3), np.zeros(0))]))
    with pytest.raises(ValueError, match='qpos of sizes \\[4, 23\\]: they were recorded in different'):
        recorded_starts.RecordedStarts((first, str(other)))


def test_the_weights_that_recorded_them_travel_with_the_states(tmp_path):
    path = tmp_path / 'starts.npz'
    weights = {'lift': '0123456789abcdef', 'stack': 'fedcba9876543210'}
    np.savez(path, **recorded_starts.to_arrays([(np.zeros(4), np.zeros(3), np.zeros(0))], 'cmd', weights))
    recorded = recorded_starts.RecordedStarts(str(path))
    assert recorded.commands == ['cmd'] and recorded.concept_weights == [weights]


def test_corrupt_weight_digests_are_refused(tmp_path):
    path = tmp_path / 'starts.npz'
    arrays = recorded_starts.to_arrays([(np.zeros(4), np.zeros(3), np.zeros(0))])
    arrays['concept_weights'] = np.array('{not json')
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match='hold corrupt concept_weights'):
        recorded_starts.RecordedStarts(str(path))


def test_shipped_relative_paths_load_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # Shipped provenance names 'assets/starts/...' from the project's folder.
    starts = recorded_starts.RecordedStarts('assets/starts/stack_handoffs.npz')
    assert len(starts) > 0
    with pytest.raises(ValueError, match="recorded starts 'assets/starts/none.npz' do not exist"):
        recorded_starts.RecordedStarts('assets/starts/none.npz')
