"""The rerun recording, read back with rerun's own reader, agrees with the loop's trace."""

import collections

import numpy as np
import rerun.chunk

from cnrl_suite import library
from cnrl_suite import timeline


def _read(path):
    """{entity: (steps, values)}, values from the entity's first data column, for time-indexed data."""
    rows = collections.defaultdict(lambda: ([], []))
    for chunk in rerun.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        data = sorted(n for n in names if ':' in n)
        if 'step' not in names or not data:
            continue
        steps, values = rows[chunk.entity_path]
        steps.extend(batch.column('step').to_pylist())
        values.extend(batch.column(data[0]).to_pylist())
    return rows


def test_recording_matches_the_trace(tmp_path):
    path = str(tmp_path / 'episode.rrd')
    loop, summaries = timeline.record_episodes(library.build('multilevel', 'scripted'), seed=1, out=path)
    assert summaries[0].success
    rows = _read(path)
    trace = loop.trace
    steps, texts = rows['/concepts/path/level_2']
    assert steps == [r.step for r in trace]
    expected = ['/'.join(r.path) if len(r.path) > 2 else '' for r in trace]
    assert [t[0] for t in texts] == expected
    _, orient_active = rows['/concepts/active/orient']
    assert sum(v[0] for v in orient_active) == sum('orient' in r.path for r in trace)
    decision_steps, decision_texts = rows['/decisions/grasp_and_stack']
    root_decisions = [d for d in loop.decision_log if d.selector == 'grasp_and_stack']
    assert decision_steps == [d.step for d in root_decisions]
    assert [t[0].split(';')[0] for t in decision_texts] == [f'grasp_and_stack chose {d.choice}'
                                                            for d in root_decisions]
    _, rewards = rows['/rewards/grasp_and_stack']
    np.testing.assert_allclose([v[0] for v in rewards], [r.rewards['grasp_and_stack'] for r in trace])
    _, ends = rows['/terminations']
    assert len(ends) == sum(len(r.terminations) for r in trace)
    scene_steps, _ = rows['/scene/prism']
    assert scene_steps == [r.step for r in trace]
