"""The rerun recording, read back with rerun's own reader: its blueprint, lanes, log, scene and episodes."""

import collections
import io
import re

import numpy as np
from PIL import Image
import pyarrow as pa
import pytest
import rerun.chunk

from cnrl_suite import hierarchy
from cnrl_suite import library
from cnrl_suite import scene
from cnrl_suite import timeline
from cnrl_suite import video


def _read(path):
    """{entity: {column: values}} of the time-indexed data, each column's rows in time order."""
    rows = collections.defaultdict(lambda: collections.defaultdict(list))
    for chunk in rerun.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if 'step' not in batch.schema.names:
            continue
        for name in batch.schema.names:
            if name == 'sim_time':  # Nanoseconds, in seconds.
                rows[chunk.entity_path][name].extend(
                    t / 1e9 for t in batch.column(name).cast(pa.int64()).to_pylist())
            elif name in ('step', 'episode') or ':' in name:
                rows[chunk.entity_path][name].extend(batch.column(name).to_pylist())
    for columns in rows.values():
        order = np.argsort(columns['step'], kind='stable')
        for name in columns:
            columns[name] = [columns[name][i] for i in order]
    return rows


def _views(path):
    """{view name: (view class, origin)} of the blueprint the recording carries."""
    reader = rerun.chunk.RrdReader(path)
    (store,) = reader.blueprints()
    views = {}
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        if 'ViewBlueprint:display_name' in batch.schema.names:
            views[batch.column('ViewBlueprint:display_name').to_pylist()[0][0]] = (
                batch.column('ViewBlueprint:class_identifier').to_pylist()[0][0],
                batch.column('ViewBlueprint:space_origin').to_pylist()[0][0])
    return views


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Episodes 2 and 3 of the scripted network at seed 1, with the front camera, and the loop."""
    path = str(tmp_path_factory.mktemp('timeline') / 'episodes.rrd')
    network = library.build('multilevel', 'scripted')
    loop = hierarchy.loop_at_episode(network, seed=1, first_episode=2)
    traces = []

    class KeepTraces:
        def write(self, event):
            if event['kind'] == 'episode':
                traces.append((list(loop.trace), list(loop.decision_log)))

    summaries = timeline.record_loop(loop, path, episodes=2, first_episode=2, recording_name='test',
                                     camera='front', loggers=[KeepTraces()])
    return path, _read(path), traces, summaries


def test_the_blueprint_shows_lanes_scene_camera_log_and_plots(recorded):
    path, rows, _, _ = recorded
    views = _views(path)
    assert views == {
        'Active concept at each level': ('StateTimeline', '/concepts'),
        'Scene': ('3D', '/scene'),
        'Camera: front': ('2D', '/camera'),
        'Decisions and ends': ('TextLog', '/log'),
        'grasp_and_stack: scores of its children': ('TimeSeries', '/decisions/grasp_and_stack/score'),
        'grasp: scores of its children': ('TimeSeries', '/decisions/grasp/score'),
        'Task reward': ('TimeSeries', '/rewards/grasp_and_stack'),
        'grasp: reward': ('TimeSeries', '/rewards/grasp'),
        'Joint velocity commands': ('TimeSeries', '/actions'),
    }
    for name, (_, origin) in views.items():  # Every view has data under its origin.
        assert any(entity.startswith(origin) for entity in rows), name


def test_lanes_hold_each_level_s_concept_where_it_changes(recorded):
    _, rows, traces, _ = recorded
    trace, _ = traces[0]
    lane = rows['/concepts/level_2']
    first_episode = [i for i, e in enumerate(lane['episode']) if e == 2]
    states = [lane['StateChange:state'][i][0] for i in first_episode]
    steps = [lane['step'][i] for i in first_episode]
    names = [r.path[2] if len(r.path) > 2 else None for r in trace]
    expected = [(r.step, n) for i, (r, n) in enumerate(zip(trace, names)) if i == 0 or n != names[i - 1]]
    assert list(zip(steps, states)) == expected + [(trace[-1].step + 1, None)]
    assert 'orient' in states and 'lift' in states


def test_decisions_name_children_and_are_on_both_timelines(recorded):
    _, rows, traces, _ = recorded
    trace, decisions = traces[0]
    log = rows['/log/decisions/grasp_and_stack']
    first = [i for i, e in enumerate(log['episode']) if e == 2]
    root = [d for d in decisions if d.selector == 'grasp_and_stack']
    assert [log['step'][i] for i in first] == [d.step for d in root]
    assert all(log['sim_time'][i] is not None for i in first)
    text = log['TextLog:text'][first[0]][0]
    assert re.fullmatch(r'grasp_and_stack chose staging_1 \[staging_1 1\.000, grasp 0\.000 \(masked\), '
                        r'staging_2 0\.000 \(masked\), stack 0\.000 \(masked\)\]', text), text
    scores = rows['/decisions/grasp/score/lift']
    grasp = [d for d in decisions if d.selector == 'grasp']
    assert [scores['Scalars:scalars'][i][0] for i, e in enumerate(scores['episode']) if e == 2] == [
        d.scores[1] for d in grasp]


def test_ends_give_what_was_measured(recorded):
    _, rows, traces, summaries = recorded
    log = rows['/log/terminations']
    ends = [t for r in traces[0][0] + traces[1][0] for t in r.terminations]
    assert [t[0] for t in log['TextLog:text']] == [timeline.termination_text(t) for t in ends]
    assert log['TextLog:text'][0][0].startswith('staging_1 ended after ')
    episodes = [t[0] for t in rows['/log/episodes']['TextLog:text']]
    assert episodes == ['episode 2 begins', f'episode 2 ended: success in {summaries[0].env_steps} steps',
                        'episode 3 begins', f'episode 3 ended: success in {summaries[1].env_steps} steps']


def test_episodes_follow_one_another_on_every_timeline(recorded):
    _, rows, traces, summaries = recorded
    rewards = rows['/rewards/grasp_and_stack']
    first, second = summaries[0].env_steps, summaries[1].env_steps
    assert rewards['episode'] == [2] * first + [3] * second
    assert rewards['step'] == list(range(1, first + 1)) + list(range(first + 2, first + second + 2))
    assert np.all(np.diff(rewards['sim_time']) > 0)
    np.testing.assert_allclose([v[0] for v in rewards['Scalars:scalars'][:first]],
                               [r.rewards['grasp_and_stack'] for r in traces[0][0]])
    decisions = rows['/log/decisions/grasp_and_stack']
    second_start = decisions['step'][decisions['episode'].index(3)]
    ends = rows['/log/terminations']
    last_end = max(s for s, e in zip(ends['step'], ends['episode']) if e == 2)
    assert second_start == first + 1 > last_end == first


def test_the_scene_poses_every_moving_geom_and_the_camera_is_on_every_step(recorded):
    _, rows, traces, summaries = recorded
    steps = summaries[0].env_steps + summaries[1].env_steps
    prism = rows['/scene/geoms/prism.prism']
    assert len(prism['Transform3D:translation']) == steps
    assert len(rows['/scene/geoms/jaco_arm.jaco_hand.finger_tip_1']['Transform3D:mat3x3']) == steps
    assert '/scene/geoms/table' not in rows  # Static: it never moves.
    goals = rows['/scene/goals']['Points3D:positions']
    assert len(goals) == steps and all(len(g) == 3 for g in goals)
    images = rows['/camera/front']['EncodedImage:blob']
    assert len(images) == steps
    assert Image.open(io.BytesIO(bytes(images[0][0]))).size == (320, 240)


def test_an_unknown_camera_is_refused(tmp_path):
    loop = hierarchy.loop_at_episode(library.build('multilevel', 'scripted'), seed=0)
    with pytest.raises(ValueError, match="no camera 'back'"):
        timeline.record_loop(loop, str(tmp_path / 'x.rrd'), camera='back')


def test_a_video_of_the_same_run(tmp_path):
    loop = hierarchy.loop_at_episode(library.build('multilevel', 'scripted'), seed=1)
    frames = video.EpisodeVideo(loop.environment, every=10)
    (summary,) = timeline.record_loop(loop, str(tmp_path / 'episode.rrd'), loggers=[frames])
    assert len(frames.frames) == (summary.env_steps + 9) // 10


def test_shapes_are_the_world_s_geoms_in_their_colours():
    import tasks  # pylint: disable=g-import-not-at-top
    env = tasks.load('grasp_and_stack', seed=0)
    env.reset()
    shapes = {s.name: s for s in scene.shapes(env.physics)}
    kinds = collections.Counter(s.kind for s in shapes.values())
    assert kinds == {'mesh': 14, 'cylinder': 6, 'box': 2, 'plane': 1}
    np.testing.assert_allclose(shapes['prism/prism'].rgba, [0.85, 0.35, 0.2, 1.0], atol=1e-6)
    np.testing.assert_allclose(shapes['cube/cube'].rgba, [0.2, 0.45, 0.8, 1.0], atol=1e-6)
    assert not shapes['table'].moving and shapes['prism/prism'].moving
    link = shapes['jaco_arm/link_1']
    assert link.triangles.max() < len(link.vertices)
    np.testing.assert_allclose(np.linalg.norm(link.normals, axis=1), 1.0, atol=1e-9)
    positions, rotations = scene.poses(env.physics, np.array([shapes['prism/prism'].geom_id]))
    np.testing.assert_array_equal(positions[0], env.physics.named.data.geom_xpos['prism/prism'])
    np.testing.assert_array_equal(rotations[0].reshape(-1), env.physics.named.data.geom_xmat['prism/prism'])
