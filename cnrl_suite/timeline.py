"""A rerun timeline of a concept network: which concept acted when, what it saw and why it ended.

`RerunTimeline` is a logger for `HierarchicalLoop`: its `write` takes the loop's events and gathers each
episode, then sends it to rerun in one `send_columns` call per entity, so logging costs microseconds per
step. Every row is on three timelines: `step` and `sim_time` run on across the episodes of a recording
(each episode starts one step after the last one ended), and `episode` is the episode's index, the one
`--episode K` of `launch.record` replays. Entities (`timeline_layout` names the roots):

- `concepts/level_<i>`: the active concept at level i, as state lanes (StateChange).
- `decisions/<selector>/score/<child>`: each decision's score of each child.
- `rewards/<selector>`: each selector's reward at every step (the root's is the task's reward).
- `actions/<joint>`: the joint velocities sent.
- `log/decisions/<selector>`, `log/terminations`, `log/episodes`: what was chosen among which
  children, each ended activation with the quantities that ended it, and where episodes start and end.
- `scene/geoms/<geom>`: MuJoCo's meshes, boxes and cylinders in their colours, posed at every step;
  `scene/goals` (Staging-1 point, Orient goal, Staging-2 point) and `scene/pinch`, labelled.
- `camera/<name>`: with `camera`, the rendered camera image at every step (JPEG).

A blueprint (`timeline_layout.blueprint`) goes with every recording, so every viewer opens it alike.
"""

import collections
import io
from typing import Optional

import numpy as np
from PIL import Image
import pyarrow as pa
import rerun as rr

from cnrl_suite import hierarchy
from cnrl_suite import scene
from cnrl_suite import timeline_layout as layout
from tasks import grasp_and_stack
from tasks import orient
from tasks.shared import concept

_FULL = grasp_and_stack.GraspAndStackConcept()
_ORIENT = orient.OrientConcept()
_GOAL_LABELS = ['Staging-1 point', 'Orient goal', 'Staging-2 point']
_GOAL_COLOURS = np.array([[255, 200, 40], [60, 220, 120], [200, 90, 255]], dtype=np.uint8)
JOINT_NAMES = ('joint_1', 'joint_2', 'joint_3', 'joint_4', 'joint_5', 'joint_6',
               'finger_1', 'finger_2', 'finger_3')
CONTROL_SECONDS = 0.05  # One environment step (20 Hz): the gap on `sim_time` between episodes.
# Lane colours, given to the network's concepts in name order.
_PALETTE = np.array([[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
                     [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]],
                    dtype=np.uint8)


def _rgba(colour) -> np.ndarray:
    return np.round(np.clip(np.asarray(colour, dtype=np.float64), 0, 1) * 255).astype(np.uint8)


def _geom_entity(shape: scene.Shape) -> str:
    return f'{layout.SCENE}/geoms/{shape.name.replace("/", ".")}'


def _shape_archetype(shape: scene.Shape):
    """The rerun archetype that draws `shape` in its geom's frame."""
    colour = _rgba(shape.rgba)
    size = shape.size
    if shape.kind == 'mesh':
        return rr.Mesh3D(vertex_positions=shape.vertices, triangle_indices=shape.triangles,
                         vertex_normals=shape.normals, albedo_factor=colour)
    if shape.kind == 'box':
        return rr.Boxes3D(half_sizes=[size], colors=[colour], fill_mode='solid')
    if shape.kind == 'plane':  # A plane of size 0 is infinite in MuJoCo; a metre square shows it.
        half = [size[0] or 1.0, size[1] or 1.0, 0.001]
        return rr.Boxes3D(half_sizes=[half], centers=[[0, 0, -0.001]], colors=[colour], fill_mode='solid')
    if shape.kind == 'cylinder':
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[colour], fill_mode='solid')
    if shape.kind == 'capsule':  # rerun's capsule runs from its origin along +z; MuJoCo's is centred.
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]],
                             colors=[colour])
    return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[colour], fill_mode='solid')


def _jpeg(pixels: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format='JPEG', quality=85)
    return buffer.getvalue()


def decision_text(decision: hierarchy.Decision, children) -> str:
    """A decision in words: what was chosen, and each child's score, the masked ones marked."""
    scores = ', '.join(f'{child} {score:.3f}' + ('' if legal else ' (masked)')
                       for child, score, legal in zip(children, decision.scores, decision.legal))
    return f'{decision.selector} chose {decision.choice} [{scores}]'


def termination_text(termination: hierarchy.Termination) -> str:
    return f'{termination.concept} ended after {termination.steps} steps: {termination.description}'


class RerunTimeline:
    """Writes a concept network's episodes to a rerun recording.

    Args:
      network: the `ConceptNetwork` being run (its concepts name the entities).
      environment: the loop's environment, whose physics gives the geoms' poses and the camera images.
      path: an .rrd file to write, or None.
      spawn: also spawn a rerun viewer; serve: also serve the recording over gRPC.
      recording_name: the name the viewer shows.
      first_episode: the index of the first episode written (on the `episode` timeline).
      camera: a camera of the world (`front`, `side`, `top_down`) to render at every step, or None.
      camera_size: (height, width) of its images.
    """

    def __init__(self, network, environment, path=None, spawn=False, serve=False,
                 recording_name='cnrl_suite', first_episode: int = 0, camera: Optional[str] = None,
                 camera_size=(240, 320)):
        if camera is not None:
            cameras = [environment.physics.model.id2name(i, 'camera')
                       for i in range(environment.physics.model.ncam)]
            if camera not in cameras:
                raise ValueError(f'the world has no camera {camera!r} (it has {cameras})')
        self._recording = rr.RecordingStream('cnrl_suite', recording_id=None)
        if path:
            self._recording.save(path)
        if spawn:
            self._recording.spawn(connect=not path)
        if serve:
            self._recording.serve_grpc()
        self._recording.send_recording_name(recording_name)
        self._recording.send_blueprint(layout.blueprint(network, camera))
        self._network = network
        self._environment = environment
        self._camera, self._camera_size = camera, tuple(camera_size)
        self._selectors = [s.name for s in network.selectors]
        self._depth = max(len(p) for p in network.paths())
        self._shapes = scene.shapes(environment.physics)
        self._moving = [s for s in self._shapes if s.moving]
        self._moving_ids = np.array([s.geom_id for s in self._moving], dtype=np.int64)
        self._episode = first_episode
        self._step_offset, self._time_offset = 0, 0.0  # Where the current episode starts.
        self._log_static()
        self._clear()

    # Static data: the shapes, the lanes' colours, the series' names.
    def _log_static(self):
        log = self._recording.log
        log(layout.SCENE, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        physics = self._environment.physics
        for shape in self._shapes:
            entity = _geom_entity(shape)
            log(entity, _shape_archetype(shape), static=True)
            if not shape.moving:
                position, rotation = scene.poses(physics, np.array([shape.geom_id]))
                log(entity, rr.Transform3D(translation=position[0], mat3x3=rotation[0]), static=True)
        names = sorted(self._network.nodes)
        colours = [_PALETTE[i % len(_PALETTE)] for i in range(len(names))]
        for level in range(self._depth):
            log(f'{layout.CONCEPTS}/level_{level}', rr.StateConfiguration(values=names, colors=colours),
                static=True)
        for selector in self._selectors:
            node = self._network[selector]
            for i, child in enumerate(node.children):
                log(f'{layout.DECISIONS}/{selector}/score/{child}',
                    rr.SeriesPoints(names=child, colors=colours[names.index(child)], markers='circle',
                                    marker_sizes=4.0), static=True)
            name = 'task reward' if selector == self._network.root else f'{selector} reward'
            log(f'{layout.REWARDS}/{selector}', rr.SeriesLines(names=name), static=True)
        for joint in JOINT_NAMES:
            log(f'{layout.ACTIONS}/{joint}', rr.SeriesLines(names=joint), static=True)
        log(f'{layout.SCENE}/goals', rr.Points3D(np.zeros((3, 3)), labels=_GOAL_LABELS, colors=_GOAL_COLOURS,
                                                 radii=0.008, show_labels=True), static=True)

    def _clear(self):
        self._steps, self._times, self._paths, self._rewards, self._actions = [], [], [], [], []
        self._positions, self._rotations, self._goals, self._pinch, self._images = [], [], [], [], []
        self._decisions = collections.defaultdict(list)  # selector: [(step, time, decision)].
        self._log = collections.defaultdict(list)  # entity: [(step, time, text, level)].
        self._now = (0, 0.0)  # The latest step and sim_time of this episode.
        self._started = False

    def _mark_start(self):
        if not self._started:
            self._started = True
            self._log[f'{layout.LOG}/episodes'].append((0, 0.0, f'episode {self._episode} begins', 'INFO'))

    def write(self, event):
        kind = event['kind']
        self._mark_start()
        if kind == 'step':
            self._write_step(event['record'], event['world'])
        elif kind == 'decision':
            decision = event['decision']
            self._decisions[decision.selector].append((*self._now, decision))
            text = decision_text(decision, self._network[decision.selector].children)
            self._log[f'{layout.LOG}/decisions/{decision.selector}'].append((*self._now, text, 'INFO'))
        elif kind == 'terminations':
            self._write_terminations(event['terminations'])
        elif kind == 'episode':
            summary = event['summary']
            level = 'INFO' if summary.success else 'ERROR'
            self._log[f'{layout.LOG}/episodes'].append(
                (*self._now, f'episode {self._episode} ended: {summary.outcome.value} in {summary.env_steps} steps',
                 level))
            self._flush()
            self._step_offset += self._now[0] + 1
            self._time_offset += self._now[1] + CONTROL_SECONDS
            self._episode += 1
            self._clear()

    def _write_step(self, record: hierarchy.StepRecord, world):
        self._now = (record.step, record.sim_time)
        self._steps.append(record.step)
        self._times.append(record.sim_time)
        self._paths.append(record.path)
        self._rewards.append(record.rewards)
        self._actions.append(record.action)
        positions, rotations = scene.poses(self._environment.physics, self._moving_ids)
        self._positions.append(positions)
        self._rotations.append(rotations)
        self._goals.append(np.stack([_FULL.staging_1_point(world), _ORIENT.goal(world),
                                     _FULL.staging_2_point(world)]))
        self._pinch.append(world.pinch_pos.copy())
        if self._camera:
            height, width = self._camera_size
            self._images.append(_jpeg(self._environment.physics.render(height=height, width=width,
                                                                       camera_id=self._camera)))
        self._write_terminations(record.terminations)

    def _write_terminations(self, terminations):
        for termination in terminations:
            if termination.reason is concept.Outcome.SUCCESS:
                level = 'INFO'
            else:
                level = 'ERROR' if termination.concept == self._network.root else 'WARN'
            self._log[f'{layout.LOG}/terminations'].append((*self._now, termination_text(termination), level))

    # Sending an episode.
    def _indexes(self, steps, times):
        steps = self._step_offset + np.asarray(steps, dtype=np.int64)
        times = self._time_offset + np.asarray(times, dtype=np.float64)
        return [rr.TimeColumn('step', sequence=steps), rr.TimeColumn('sim_time', duration=times),
                rr.TimeColumn('episode', sequence=np.full(len(steps), self._episode, dtype=np.int64))]

    def _flush(self):
        send = self._recording.send_columns
        for entity, rows in self._log.items():
            send(entity, indexes=self._indexes([r[0] for r in rows], [r[1] for r in rows]),
                 columns=rr.TextLog.columns(text=[r[2] for r in rows], level=[r[3] for r in rows]))
        for selector, rows in self._decisions.items():
            index = self._indexes([r[0] for r in rows], [r[1] for r in rows])
            for i, child in enumerate(self._network[selector].children):
                send(f'{layout.DECISIONS}/{selector}/score/{child}', indexes=index,
                     columns=rr.Scalars.columns(scalars=[r[2].scores[i] for r in rows]))
        if not self._steps:
            return
        self._send_lanes()
        index = self._indexes(self._steps, self._times)
        for selector in self._selectors:
            rewards = [r.get(selector, np.nan) for r in self._rewards]
            send(f'{layout.REWARDS}/{selector}', indexes=index, columns=rr.Scalars.columns(scalars=rewards))
        actions = np.asarray(self._actions)
        for joint, name in enumerate(JOINT_NAMES):
            send(f'{layout.ACTIONS}/{name}', indexes=index, columns=rr.Scalars.columns(scalars=actions[:, joint]))
        positions, rotations = np.stack(self._positions), np.stack(self._rotations)
        for g, shape in enumerate(self._moving):
            send(_geom_entity(shape), indexes=index,
                 columns=rr.Transform3D.columns(translation=positions[:, g], mat3x3=rotations[:, g]))
        send(f'{layout.SCENE}/goals', indexes=index,
             columns=rr.Points3D.columns(positions=np.concatenate(self._goals)).partition([3] * len(self._goals)))
        send(f'{layout.SCENE}/pinch', indexes=index,
             columns=rr.Points3D.columns(positions=np.asarray(self._pinch)))
        if self._images:
            send(f'{layout.CAMERA}/{self._camera}', indexes=index,
                 columns=rr.EncodedImage.columns(blob=self._images, media_type=['image/jpeg'] * len(self._images)))

    def _send_lanes(self):
        """Each level's active concept where it changes, and no concept one step after the episode."""
        for level in range(self._depth):
            names = [p[level] if len(p) > level else None for p in self._paths]
            rows = [i for i, name in enumerate(names) if i == 0 or name != names[i - 1]]
            steps = [self._steps[i] for i in rows] + [self._steps[-1] + 1]
            times = [self._times[i] for i in rows] + [self._times[-1] + CONTROL_SECONDS]
            states = [names[i] for i in rows] + [None]
            self._recording.send_columns(f'{layout.CONCEPTS}/level_{level}', indexes=self._indexes(steps, times),
                                         columns=rr.StateChange.columns(state=pa.array(states, type=pa.string())))

    def close(self):
        if self._steps or self._decisions:
            self._flush()
        self._clear()
        self._recording.flush()
        self._recording.disconnect()


def record_episodes(network, seed: int, out: str, episodes: int = 1, first_episode: int = 0,
                    spawn: bool = False, serve: bool = False, recording_name: str = 'concept-network',
                    camera: Optional[str] = None):
    """Runs `episodes` episodes of `network` on the full task seeded with `seed` into the recording
    `out`, after drawing the starts of the `first_episode` before them, so that episode K of an evaluation at that seed is
    the one recorded with `first_episode=K`.

    Returns:
      The loop (its trace is the last episode's) and the recorded episodes' summaries.
    """
    loop = hierarchy.loop_at_episode(network, seed, first_episode)
    summaries = record_loop(loop, out, episodes, first_episode, spawn, serve, recording_name, camera)
    return loop, summaries


def record_loop(loop: hierarchy.HierarchicalLoop, out: str, episodes: int = 1, first_episode: int = 0,
                spawn: bool = False, serve: bool = False, recording_name: str = 'concept-network',
                camera: Optional[str] = None, loggers=()):
    """Runs `episodes` episodes of `loop` into the recording `out`, their indices counted from
    `first_episode`; the recording's name ends with them. `loggers` are told of the same events (a
    `video.EpisodeVideo` of the loop's environment makes a video of the same episodes).

    Returns:
      The episodes' summaries.
    """
    if episodes <= 0:
        raise ValueError(f'`episodes` must be positive, got {episodes}')
    last = first_episode + episodes - 1
    name = f'{recording_name}-episode{first_episode}' + (f'-{last}' if last > first_episode else '')
    logger = RerunTimeline(loop.network, loop.environment, path=out, spawn=spawn, serve=serve,
                           recording_name=name, first_episode=first_episode, camera=camera)
    loop.logger, loop.keep_trace = hierarchy.Loggers([logger, *loggers]), True
    try:
        return [loop.run_episode() for _ in range(episodes)]
    finally:
        logger.close()
