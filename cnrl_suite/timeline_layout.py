"""The layout a rerun timeline opens with: which concept acted when, on top of the scene and the numbers.

Without a blueprint each rerun viewer lays out its own grid of a few entities, different in the native
and the web viewer. `blueprint` says what to show: the active concept at every level as coloured lanes,
the 3D scene, the camera, the log of decisions and ends, each selector's scores and reward, and the
joint commands, with the time panel on the `step` timeline.
"""

from typing import Optional

import rerun.blueprint as rrb

# Entity roots a `RerunTimeline` writes; the layout and the logger share them.
CONCEPTS = 'concepts'  # concepts/level_<i>: the active concept at level i, as a state lane.
SCENE = 'scene'
CAMERA = 'camera'
LOG = 'log'  # log/decisions/<selector>, log/terminations, log/episodes.
DECISIONS = 'decisions'  # decisions/<selector>/score/<child>.
REWARDS = 'rewards'  # rewards/<selector>; the root's is the task's reward.
ACTIONS = 'actions'  # actions/<joint>.


def blueprint(network, camera: Optional[str] = None) -> rrb.Blueprint:
    """The layout for a recording of `network`, with a camera view when `camera` images are logged."""
    selectors = [s.name for s in network.selectors]
    middle = [rrb.Spatial3DView(origin=f'/{SCENE}', name='Scene',
                                eye_controls=rrb.EyeControls3D(position=(0.65, -0.6, 0.55),
                                                               look_target=(0.0, 0.12, 0.12),
                                                               eye_up=(0.0, 0.0, 1.0)))]
    if camera:
        middle.append(rrb.Spatial2DView(origin=f'/{CAMERA}', name=f'Camera: {camera}'))
    middle.append(rrb.TextLogView(origin=f'/{LOG}', name='Decisions and ends',
                                  columns=rrb.TextLogColumns(timeline_columns=['step'],
                                                             text_log_columns=['loglevel', 'body'])))
    plots = [rrb.TimeSeriesView(origin=f'/{DECISIONS}/{s}/score', name=f'{s}: scores of its children')
             for s in selectors]
    plots += [rrb.TimeSeriesView(origin=f'/{REWARDS}/{s}',
                                 name='Task reward' if s == network.root else f'{s}: reward')
              for s in selectors]
    plots.append(rrb.TimeSeriesView(origin=f'/{ACTIONS}', name='Joint velocity commands'))
    layout = rrb.Vertical(
        rrb.StateTimelineView(origin=f'/{CONCEPTS}', name='Active concept at each level'),
        rrb.Horizontal(*middle, column_shares=[3, 2, 2] if camera else [3, 2]),
        rrb.Horizontal(*plots),
        row_shares=[2, 5, 3])
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state='collapsed'),
                         rrb.SelectionPanel(state='collapsed'),
                         rrb.TimePanel(state='collapsed', timeline='step', play_state='paused'))
