"""Start states recorded where a concept network hands a concept over, replayed as a task's starts.

A concept trained only from parametric starts meets states in the network that its task never drew
(Stack: a prism that slid in the grip on the way, a tilted hand). `python -m launch.handoffs
--save-starts FILE` writes the full physics state (qpos, qvel, act) at every activation of a concept;
a task given that file restores one of them at random in place of drawing a start. Every task shares
one MJCF world, so a state recorded in `grasp_and_stack` is a state of the concept's task.
"""

import json
import os

import mujoco
import numpy as np

from tasks.shared import assets

FORMAT = 'cnrl_suite.recorded_starts/1'
_ARRAYS = ('qpos', 'qvel', 'act')


def to_arrays(physics_states, command: str = '', concept_weights=None) -> dict:
    """The npz arrays of `physics_states`, a list of (qpos, qvel, act) as `physics_state` returns, with
    their provenance: the `command` that recorded them and the digests of the `concept_weights` that
    ran the network they were recorded in."""
    if not physics_states:
        raise ValueError('no start states to save')
    arrays = stack_states(physics_states)
    arrays['format'] = np.array(FORMAT)
    arrays['command'] = np.array(command)
    arrays['concept_weights'] = np.array(json.dumps(concept_weights or {}, sort_keys=True))
    return arrays


def stack_states(physics_states) -> dict:
    """{'qpos', 'qvel', 'act'}: a row per state of `physics_states` ((qpos, qvel, act) tuples, as
    `physics_state` returns); (0, 0) arrays for none."""
    return {name: (np.stack([state[i] for state in physics_states]) if physics_states else np.zeros((0, 0)))
            for i, name in enumerate(_ARRAYS)}


def unstack_states(arrays) -> list:
    """The (qpos, qvel, act) tuples `stack_states` stacked, copied out of `arrays`."""
    return [tuple(arrays[name][k].copy() for name in _ARRAYS) for k in range(len(arrays['qpos']))]


def _load(path: str) -> dict:
    """The arrays of one recorded-starts file, checked for format, completeness and finiteness."""
    path = assets.project_path(path)
    if not os.path.exists(path):
        raise ValueError(f'recorded starts {path!r} do not exist; write them with '
                                '`python -m launch.handoffs --save-starts`')
    if os.path.isdir(path):
        raise ValueError(f'recorded starts {path!r} name a folder, not an npz file')
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError('an .npy array, not an npz archive')
        with data:
            stored = {name: data[name] for name in data.files}
    except Exception as e:  # zipfile.BadZipFile, EOFError, OSError, ValueError, ... from numpy.
        raise ValueError(f'recorded starts {path!r} are corrupt or not an npz file '
                         f'({type(e).__name__}: {e})') from e
    if str(stored.get('format', '')) != FORMAT:
        raise ValueError(f'{path!r} is not a recorded-starts file (format {stored.get("format")!r}, '
                         f'expected {FORMAT!r})')
    missing = [name for name in _ARRAYS if name not in stored]
    if missing:
        raise ValueError(f'recorded starts {path!r} lack arrays {missing}')
    if any(stored[name].ndim != 2 for name in _ARRAYS):
        raise ValueError(f'recorded starts {path!r} hold arrays that are not one state per row')
    counts = {stored[name].shape[0] for name in _ARRAYS}
    if len(counts) != 1 or not counts.pop():
        raise ValueError(f'recorded starts {path!r} hold no states or arrays of unequal length')
    for name in _ARRAYS:
        if not np.issubdtype(stored[name].dtype, np.floating) or not np.all(np.isfinite(stored[name])):
            raise ValueError(f'recorded starts {path!r} hold {name} that is not finite floats')
    try:
        stored['concept_weights'] = json.loads(str(stored.get('concept_weights', '{}')))
    except json.JSONDecodeError as e:
        raise ValueError(f'recorded starts {path!r} hold corrupt concept_weights ({e})') from e
    return stored


class RecordedStarts:
    """The start states in one file or several, checked against the model they will be restored into."""

    def __init__(self, paths):
        paths = (paths,) if isinstance(paths, str) else tuple(paths)
        if not paths:
            raise ValueError('recorded starts name no file')
        files = [_load(path) for path in paths]
        for name in _ARRAYS:
            widths = {f[name].shape[1] for f in files}
            if len(widths) != 1:
                raise ValueError(f'recorded starts {list(paths)} have {name} of sizes {sorted(widths)}: '
                                 'they were recorded in different worlds')
        self.path = paths[0] if len(paths) == 1 else list(paths)
        self.commands = [str(f.get('command', '')) for f in files]  # How each file was recorded.
        # With which concepts' weights ({} where scripted, or recorded before the digests were kept).
        self.concept_weights = [f['concept_weights'] for f in files]
        self.qpos, self.qvel, self.act = (np.concatenate([f[name] for f in files]) for name in _ARRAYS)

    def __len__(self):
        return self.qpos.shape[0]

    def check_model(self, model) -> None:
        """Raises ValueError unless the states have this model's sizes."""
        sizes = {'qpos': model.nq, 'qvel': model.nv, 'act': model.na}
        for name, size in sizes.items():
            if getattr(self, name).shape[1] != size:
                raise ValueError(f'recorded starts {self.path!r} have {name} of size '
                                 f'{getattr(self, name).shape[1]}, this model {size}: they were '
                                 'recorded in another world')

    def restore(self, physics, random_state) -> int:
        """Sets `physics` to one recorded state drawn at random; returns its index."""
        index = random_state.randint(len(self))
        restore_state(physics, (self.qpos[index], self.qvel[index], self.act[index]))
        return index


def or_parametric(initialize, paths, share: float):
    """A task's start initializer that restores one of the states recorded in `paths` for `share` of
    its resets and draws the task's parametric start (`initialize`) for the rest; `initialize`
    itself where `paths` is None, so that a task without recorded starts draws exactly what it did."""
    if paths is None:
        return initialize
    recorded = RecordedStarts(paths)

    def initialize_or_restore(physics, world, poser, random_state):
        if random_state.uniform() < share:
            recorded.check_model(physics.model)
            recorded.restore(physics, random_state)
            return
        initialize(physics, world, poser, random_state)

    initialize_or_restore.check_model = recorded.check_model
    return initialize_or_restore


def physics_state(physics):
    """(qpos, qvel, act) of `physics`, copied."""
    return physics.data.qpos.copy(), physics.data.qvel.copy(), physics.data.act.copy()


def restore_state(physics, state) -> None:
    """Sets `physics` to `state`, a (qpos, qvel, act) as `physics_state` returns, and recomputes the
    derived quantities (positions of bodies, contacts) from it."""
    qpos, qvel, act = state
    physics.data.qpos[:] = qpos
    physics.data.qvel[:] = qvel
    if act.size:
        physics.data.act[:] = act
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
