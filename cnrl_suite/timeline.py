"""A rerun timeline of a concept network: which concept acted when, and what it saw.

The only module that imports rerun. `RerunTimeline` is a logger for `HierarchicalLoop`: its `write`
takes the loop's events and gathers each episode, then sends it to rerun in one `send_columns` call
per entity, so logging costs microseconds per step. Entities, each on the `step` and `sim_time`
timelines:

- `concepts/path/level_<i>`: the active concept at each level (text), e.g. grasp_and_stack/grasp/orient.
- `concepts/active/<name>`: 1.0 while a concept is active, else 0.0.
- `rewards/<selector>`: each selector's reward at every step.
- `decisions/<selector>`: each decision (text: choice, scores, mask) and `decisions/<selector>/score/<child>`.
- `terminations`: each ended activation and its reason.
- `scene/...`: the arm's links, the prism and cube boxes, the pinch point and the staging goals.
"""

import collections

import numpy as np
import rerun as rr

from cnrl_suite import hierarchy
from tasks import grasp_and_stack
from tasks import orient
from tasks.shared import constants

_PRISM_HALF_SIZE = constants.PRISM_HALF_SIZE
_CUBE_HALF_SIZE = np.full(3, constants.CUBE_HALF_SIZE)
_FULL = grasp_and_stack.GraspAndStackConcept()
_ORIENT = orient.OrientConcept()


def _xyzw(quat_wxyz):
    return np.array([quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0]])


class RerunTimeline:
    """Writes a concept network's episodes to a rerun recording.

    Args:
      network: the `ConceptNetwork` being run (its concepts name the entities).
      environment: the loop's environment, whose physics gives the arm's link positions.
      path: an .rrd file to write, or None.
      spawn: also spawn a rerun viewer; serve: also serve the recording over gRPC.
    """

    def __init__(self, network, environment, path=None, spawn=False, serve=False,
                 recording_name='cnrl_suite'):
        self._recording = rr.RecordingStream('cnrl_suite', recording_id=None)
        if path:
            self._recording.save(path)
        if spawn:
            self._recording.spawn(connect=not path)
        if serve:
            self._recording.serve_grpc()
        self._recording.send_recording_name(recording_name)
        self._network = network
        self._environment = environment
        self._concepts = sorted(network.nodes)
        self._selectors = [s.name for s in network.selectors]
        self._depth = max(len(p) for p in network.paths())
        self._arm_bodies = None
        self._episode_offset = 0  # Steps of earlier episodes, so episodes follow on the step timeline.
        self._clear()
        self._recording.log('scene', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _clear(self):
        self._steps, self._times = [], []
        self._paths, self._rewards, self._actions = [], [], []
        self._links, self._prism, self._cube, self._pinch, self._goals = [], [], [], [], []
        self._decisions = collections.defaultdict(list)
        self._terminations = []

    def _link_positions(self):
        physics = self._environment.physics
        if self._arm_bodies is None:
            task = self._environment.task
            bodies = task.world.arm.mjcf_model.find_all('body')
            self._arm_bodies = np.array([physics.bind(b).element_id for b in bodies])
        return np.array(physics.data.xpos[self._arm_bodies])

    def write(self, event):
        kind = event['kind']
        if kind == 'step':
            record, world = event['record'], event['world']
            self._steps.append(self._episode_offset + record.step)
            self._times.append(record.sim_time)
            self._paths.append(record.path)
            self._rewards.append(record.rewards)
            self._actions.append(record.action)
            self._links.append(self._link_positions())
            self._prism.append((world.prism_pos.copy(), _xyzw(world.prism_quat)))
            self._cube.append((world.cube_pos.copy(), _xyzw(world.cube_quat)))
            self._pinch.append(world.pinch_pos.copy())
            self._goals.append(np.stack([_FULL.staging_1_point(world), _ORIENT.goal(world),
                                         _FULL.staging_2_point(world)]))
            for termination in record.terminations:
                self._terminations.append((self._episode_offset + record.step, record.sim_time,
                                           f'{termination.concept} ended: {termination.how} after '
                                           f'{termination.steps} steps'))
        elif kind == 'decision':
            decision = event['decision']
            self._decisions[decision.selector].append((self._episode_offset + decision.step, decision))
        elif kind == 'episode':
            self._flush()
            self._episode_offset = self._steps[-1] if self._steps else self._episode_offset
            self._clear()

    def _indexes(self, steps, times=None):
        steps = np.asarray(steps, dtype=np.int64)
        if times is None:
            return [rr.TimeColumn('step', sequence=steps)]
        return [rr.TimeColumn('step', sequence=steps), rr.TimeColumn('sim_time', duration=np.asarray(times))]

    def _flush(self):
        if not self._steps:
            return
        send = self._recording.send_columns
        index = self._indexes(self._steps, self._times)
        for level in range(self._depth):
            names = ['/'.join(p[:level + 1]) if len(p) > level else '' for p in self._paths]
            send(f'concepts/path/level_{level}', indexes=index, columns=rr.TextLog.columns(text=names))
        for name in self._concepts:
            active = [float(name in p) for p in self._paths]
            send(f'concepts/active/{name}', indexes=index, columns=rr.Scalars.columns(scalars=active))
        for selector in self._selectors:
            rewards = [r.get(selector, np.nan) for r in self._rewards]
            send(f'rewards/{selector}', indexes=index, columns=rr.Scalars.columns(scalars=rewards))
        actions = np.asarray(self._actions)
        for joint in range(actions.shape[1]):
            send(f'actions/joint_{joint + 1}', indexes=index,
                 columns=rr.Scalars.columns(scalars=actions[:, joint]))
        links = np.concatenate(self._links)
        send('scene/arm', indexes=index,
             columns=rr.LineStrips3D.columns(strips=list(self._links)).partition([1] * len(self._links)))
        send('scene/arm_joints', indexes=index,
             columns=rr.Points3D.columns(positions=links).partition([len(l) for l in self._links]))
        for entity, boxes, half in (('scene/prism', self._prism, _PRISM_HALF_SIZE),
                                    ('scene/cube', self._cube, _CUBE_HALF_SIZE)):
            send(entity, indexes=index, columns=rr.Boxes3D.columns(
                centers=[b[0] for b in boxes], quaternions=[b[1] for b in boxes],
                half_sizes=[half] * len(boxes)))
        send('scene/pinch', indexes=index, columns=rr.Points3D.columns(positions=np.asarray(self._pinch)))
        goals = np.concatenate(self._goals)
        send('scene/goals', indexes=index,
             columns=rr.Points3D.columns(positions=goals).partition([3] * len(self._goals)))
        for selector, entries in self._decisions.items():
            node = self._network[selector]
            steps = [s for s, _ in entries]
            texts = [f'{d.selector} chose {d.choice}; scores {np.round(d.scores, 3).tolist()}; '
                     f'legal {d.legal.astype(int).tolist()}' for _, d in entries]
            send(f'decisions/{selector}', indexes=self._indexes(steps),
                 columns=rr.TextLog.columns(text=texts))
            for i, child in enumerate(node.children):
                send(f'decisions/{selector}/score/{child}', indexes=self._indexes(steps),
                     columns=rr.Scalars.columns(scalars=[d.scores[i] for _, d in entries]))
        if self._terminations:
            send('terminations', indexes=self._indexes([t[0] for t in self._terminations],
                                                       [t[1] for t in self._terminations]),
                 columns=rr.TextLog.columns(text=[t[2] for t in self._terminations]))

    def close(self):
        self._flush()
        self._clear()
        self._recording.flush()
        self._recording.disconnect()


def record_episodes(network, seed: int, out: str, episodes: int = 1, first_episode: int = 0,
                    spawn: bool = False, serve: bool = False, recording_name: str = 'concept-network'):
    """Runs `episodes` episodes of `network` on the full task seeded with `seed` into the recording
    `out`, after `first_episode` unrecorded ones, so that episode K of an evaluation at that seed is
    the one recorded with `first_episode=K`.

    Returns:
      The loop (its trace is the last episode's) and the recorded episodes' summaries.
    """
    if episodes <= 0:
        raise ValueError(f'`episodes` must be positive, got {episodes}')
    loop = hierarchy.loop_at_episode(network, seed, first_episode)
    logger = RerunTimeline(network, loop.environment, path=out, spawn=spawn, serve=serve,
                           recording_name=recording_name)
    loop.logger, loop.keep_trace = logger, True
    summaries = [loop.run_episode() for _ in range(episodes)]
    logger.close()
    return loop, summaries
