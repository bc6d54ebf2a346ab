"""Where a control concept starts in a concept network, against where its own task starts it.

A concept trained in its own task only works in a network if the task's starts cover the states the
network hands it. `network_starts` runs the network's episodes and records the world at every activation
of one concept, with how that activation ended; `task_starts` resets the concept's task. The measures:
the arm's joint speed, the hand's tilt from pointing down, the prism's centre in the pinch frame and its
turn about the finger line, and the concept's own errors where its definition has them (Orient's and
Stack's distance, theta_xy and theta_z).
"""

import collections

import numpy as np

from cnrl_suite import hierarchy
from cnrl_suite import progress as progress_bars
import tasks
from tasks.shared import constants
from tasks.shared import geometry
from tasks.shared import recorded_starts
from tasks.shared.concept import Outcome

PERCENTILES = (0, 5, 25, 50, 75, 95, 100)


def start_measures(world, definition) -> dict:
    """The measures of one start state, each a float."""
    pinch = world.pinch_xmat.reshape(3, 3)
    prism_in_pinch = pinch.T @ (world.prism_pos - world.pinch_pos)
    prism_axes_in_pinch = pinch.T @ world.prism_xmat.reshape(3, 3)
    face = prism_axes_in_pinch[:, 2] * (np.sign(prism_axes_in_pinch[2, 2]) or 1.)  # The face nearest z.
    measures = {
        'arm_speed': float(np.linalg.norm(world.joint_vel[:constants.NUM_ARM_JOINTS])),
        'hand_tilt_deg': geometry.tilt_degrees(world.pinch_xmat),  # Pinch z points down.
        'prism_in_pinch_x': float(prism_in_pinch[0]),
        'prism_in_pinch_y': float(prism_in_pinch[1]),
        'prism_in_pinch_z': float(prism_in_pinch[2]),
        'prism_pivot_deg': float(np.degrees(np.arctan2(face[1], face[2]))),
    }
    if hasattr(definition, 'errors'):
        distance, theta_xy, theta_z = definition.errors(world)
        measures.update(error_distance=float(distance), error_theta_xy=float(theta_xy),
                        error_theta_z=float(theta_z))
    return measures


class ActivationRecorder:
    """A loop logger that keeps the measures at the start and end of every activation of one concept,
    and how it ended; and the physics state at each activation's start, or at its `save_at_step`-th
    step for the activations still running then (a concept's slow cases: a Stack still short of the
    cube's top after 25 steps)."""

    def __init__(self, loop, concept_name, definition, save_at_step: int = 0):
        if save_at_step < 0:
            raise ValueError(f'`save_at_step` must be 0 (the start) or a later step, got {save_at_step}')
        self._loop, self._name, self._definition = loop, concept_name, definition
        self._save_at_step = save_at_step
        self._open = None
        self._steps = 0  # Steps of the open activation.
        self.activations = []  # (start measures, end measures, outcome value).
        self.physics_states = []  # (qpos, qvel, act) at each activation's start or save_at_step-th step.

    def _save_state(self):
        self.physics_states.append(recorded_starts.physics_state(self._loop.environment.physics))

    def write(self, event):
        if event['kind'] == 'decision' and event['decision'].choice == self._name:
            self._open, self._steps = start_measures(self._loop.world, self._definition), 0
            if self._save_at_step == 0:
                self._save_state()
        elif event['kind'] == 'step' and self._open is not None:
            self._steps += 1
            for termination in event['record'].terminations:
                if termination.concept == self._name:
                    end = start_measures(self._loop.world, self._definition)
                    self.activations.append((self._open, end, termination.reason.value))
                    self._open = None
                    return
            if self._steps == self._save_at_step:
                self._save_state()


def network_starts(concept_name, network, episodes, seed, progress: bool = False, save_at_step: int = 0):
    """Runs `episodes` episodes of `network` at `seed`, recording every activation of `concept_name`
    (with a progress bar if `progress`; states as `ActivationRecorder` keeps them at `save_at_step`);
    returns the recorder and the episodes' successes."""
    if concept_name not in network.nodes or network[concept_name].is_selector:
        controls = sorted(n for n in network.nodes if not network[n].is_selector)
        raise ValueError(f'{concept_name!r} is not a control concept of the network (it has {controls})')
    definition = network[concept_name].definition
    loop = hierarchy.HierarchicalLoop(network, tasks.load('grasp_and_stack', seed=seed), keep_trace=False)
    recorder = ActivationRecorder(loop, concept_name, definition, save_at_step)
    loop.logger = recorder
    successes = sum(loop.run_episode().success for _ in progress_bars.bar(
        range(episodes), desc=f'{concept_name} hand-offs', unit='episode', disable=not progress))
    return recorder, successes


def task_starts(concept_name, episodes, seed, overrides=None):
    env = tasks.load(concept_name, seed=seed, **(overrides or {}))
    definition = env.task.definition
    starts = []
    for _ in range(episodes):
        env.reset()
        starts.append(start_measures(env.task.world_state, definition))
    return starts


def percentiles(rows) -> dict:
    if not rows:
        return {}
    return {key: np.percentile([r[key] for r in rows], PERCENTILES).round(4).tolist() for key in rows[0]}



def compare(concept_name, network, episodes, seed, task_episodes, overrides=None, save_at_step: int = 0):
    """The percentiles of each start measure in `concept_name`'s task and in `network`, split by how
    the network's activations ended; returns (the comparison's JSON, the recorder, which keeps physics
    states at `save_at_step`)."""
    recorder, successes = network_starts(concept_name, network, episodes, seed, save_at_step=save_at_step)
    in_network = recorder.activations
    # The staging concepts are classical: they have no task of their own to compare with.
    in_task = task_starts(concept_name, task_episodes, seed, overrides) if concept_name in tasks.TASKS else []
    endings = collections.Counter(outcome for _, _, outcome in in_network)
    succeeded = [start for start, _, outcome in in_network if outcome == Outcome.SUCCESS.value]
    failed = [(start, end) for start, end, outcome in in_network if outcome != Outcome.SUCCESS.value]
    result = dict(network_successes=successes, activations=len(in_network),
                  activation_endings=dict(endings.most_common()), percentiles=list(PERCENTILES),
                  task=percentiles(in_task), task_starts=len(in_task),
                  network_succeeded=percentiles(succeeded), succeeded_starts=len(succeeded),
                  network_failed=percentiles([start for start, _ in failed]),
                  network_failed_at_end=percentiles([end for _, end in failed]), failed_starts=len(failed))
    return result, recorder
