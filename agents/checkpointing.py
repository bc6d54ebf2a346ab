"""Atomic, versioned checkpoints of agent state.

A checkpoint is one ``.npz`` file (loaded with ``allow_pickle=False``, so opening a
file can never run code) holding named numpy arrays plus a JSON header carrying the
format version, the agent kind, the agent's config dict and small JSON-able extras
(step counters, numpy RNG state).

Writes are atomic: the file is written to a temporary file in the same directory,
fsync'ed and moved over the target with `os.replace`, so a crash leaves either the old
checkpoint or the new one, never a torn file. Anything wrong on reading raises
`CheckpointError` naming the file and the problem.
"""

import dataclasses
import json
import os
import tempfile
from typing import Any, Dict, Mapping, NamedTuple, Optional

import jax
import numpy as np

FORMAT_VERSION = 1
_HEADER_KEY = '__header__'


class CheckpointError(Exception):
    """A checkpoint file is missing, corrupt, or does not fit the agent reading it."""

    def __init__(self, path: str, problem: str):
        super().__init__(f'checkpoint {path!r}: {problem}')
        self.path = path
        self.problem = problem


class Checkpoint(NamedTuple):
    """What `load` returns."""
    config: Dict[str, Any]
    arrays: Dict[str, np.ndarray]
    extra: Dict[str, Any]


def save(path: str, *, agent: str, config: Mapping[str, Any],
         arrays: Mapping[str, np.ndarray], extra: Optional[Mapping[str, Any]] = None) -> None:
    """Writes a checkpoint atomically (temp file in the same dir, fsync, os.replace).

    Args:
      path: destination file; its directory must exist.
      agent: agent kind, e.g. 'trpo'; `load` checks it.
      config: the agent's config as a JSON-able dict.
      arrays: named numpy arrays (jax arrays are converted); no object dtypes.
      extra: small JSON-able values (counters, RNG state).
    """
    header = json.dumps({'format_version': FORMAT_VERSION, 'agent': agent,
                         'config': dict(config), 'extra': dict(extra or {})})
    payload = {}
    for name, value in arrays.items():
        if name == _HEADER_KEY:
            raise ValueError(f'array name {name!r} is reserved')
        value = np.asarray(value)
        if value.dtype == object:
            raise ValueError(f'array {name!r} has object dtype; only numeric arrays are saved')
        payload[name] = value
    payload[_HEADER_KEY] = np.frombuffer(header.encode('utf-8'), dtype=np.uint8)

    write_atomically(path, lambda f: np.savez(f, **payload))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_CREATED_FILE_MODE = 0o666 & ~_umask()  # The mode `open(path, 'w')` gives a new file.


def write_atomically(path: str, write) -> None:
    """Calls `write(binary_file)` on a temporary file beside `path`, then renames it over `path`.

    The temporary file is fsync'ed before the rename and the directory after it, so a crash leaves
    either the old file or the new one, never a torn file.
    """
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp_path = tempfile.mkstemp(dir=directory, prefix='.' + os.path.basename(path),
                                    suffix='.tmp')
    try:
        os.fchmod(fd, _CREATED_FILE_MODE)  # mkstemp's 0600 would hide the file from the user's group.
        with os.fdopen(fd, 'wb') as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        if os.path.exists(tmp_path):
            os.remove(tmp_path)
        raise
    try:  # Make the rename itself durable.
        dir_fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass  # Some filesystems refuse fsync on directories.


def check_extras_match(path: str, extra: Mapping[str, Any], expected: Mapping[str, Any]) -> None:
    """Raises CheckpointError unless each `expected` value equals the checkpoint's stored extra."""
    for name, value in expected.items():
        if extra.get(name) != value:
            raise CheckpointError(path, f'{name} is {extra.get(name)!r}, this agent has {value!r}')


def extra(path: str) -> Dict[str, Any]:
    """The `extra` a checkpoint was saved with (its counters, sizes and run state); reads only the header.

    Raises:
      CheckpointError: the file is missing or not a checkpoint.
    """
    header, _ = _read(path, header_only=True)
    return header.get('extra', {})


def run_state(path: str) -> Optional[Dict[str, Any]]:
    """The training run's state saved in checkpoint `path` with the agent (`save(..., extra=
    {'run_state': ...})`), or None where it holds none; reads only the header.

    Raises:
      CheckpointError: the file is missing or not a checkpoint.
    """
    return extra(path).get('run_state') or None


def _read(path: str, header_only: bool = False):
    """(header, arrays) of the checkpoint at `path` (arrays empty with `header_only`), the header
    checked to be a JSON object."""
    if not os.path.isfile(path):
        raise CheckpointError(path, 'no such file')
    try:
        with np.load(path, allow_pickle=False) as data:
            names = [_HEADER_KEY] if header_only and _HEADER_KEY in data.files else data.files
            arrays = {name: data[name] for name in names}
    except Exception as e:  # zipfile.BadZipFile, EOFError, ValueError, OSError...
        raise CheckpointError(path, f'corrupt or unreadable ({type(e).__name__}: {e})') from e
    if _HEADER_KEY not in arrays:
        raise CheckpointError(path, 'no header; not a checkpoint written by agents.checkpointing')
    try:
        header = json.loads(arrays.pop(_HEADER_KEY).tobytes().decode('utf-8'))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(path, f'corrupt header ({e})') from e
    if not isinstance(header, dict):
        raise CheckpointError(path, 'corrupt header (not a JSON object)')
    return header, arrays


def load(path: str, *, agent: str, config_cls: Optional[type] = None) -> Checkpoint:
    """Reads and validates a checkpoint written by `save`.

    Args:
      path: the file.
      agent: the agent kind expected.
      config_cls: a config dataclass; the stored config must have exactly its fields.

    Raises:
      CheckpointError: unreadable/corrupt file, wrong format version, wrong agent kind,
        a config whose fields differ from `config_cls`, or an array holding NaN or inf.
    """
    header, arrays = _read(path)
    version = header.get('format_version')
    if version != FORMAT_VERSION:
        raise CheckpointError(path, f'format version {version!r}, this code reads {FORMAT_VERSION}')
    if header.get('agent') != agent:
        raise CheckpointError(path, f'holds a {header.get("agent")!r} agent, expected {agent!r}')
    config = header.get('config')
    if not isinstance(config, dict):
        raise CheckpointError(path, 'header has no config dict')
    if config_cls is not None:
        expected = {f.name for f in dataclasses.fields(config_cls)}
        # Fields added since the checkpoint was written read as their defaults, which keep the old
        # behaviour; a field the code does not know is an incompatible checkpoint.
        defaulted = {f.name for f in dataclasses.fields(config_cls)
                     if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING}
        missing = expected - set(config)
        if set(config) - expected or missing - defaulted:
            raise CheckpointError(
                path, f'config fields do not match {config_cls.__name__}: missing '
                f'{sorted(missing - defaulted)}, unexpected {sorted(set(config) - expected)}')
    for name, value in arrays.items():  # Weights, statistics and replay hold only finite numbers.
        if np.issubdtype(value.dtype, np.inexact) and not np.isfinite(value).all():
            raise CheckpointError(path, f'array {name!r} holds NaN or infinite values')
    return Checkpoint(config=config, arrays=arrays, extra=header.get('extra', {}))


def config_to_dict(config: Any) -> Dict[str, Any]:
    """A config dataclass as a JSON-able dict (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def config_from_dict(config_cls: type, config: Mapping[str, Any]) -> Any:
    """Inverse of `config_to_dict`: lists go back to tuples."""
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in config.items()}
    return config_cls(**values)


def flatten_tree(prefix: str, tree: Any) -> Dict[str, np.ndarray]:
    """Names every leaf of a pytree `prefix/<keypath>` and converts it to numpy."""
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {prefix + jax.tree_util.keystr(kp): np.asarray(leaf) for kp, leaf in leaves}


def unflatten_like(path: str, prefix: str, template: Any,
                   arrays: Mapping[str, np.ndarray]) -> Any:
    """Rebuilds a pytree shaped like `template` from `flatten_tree` arrays.

    Raises:
      CheckpointError: a leaf is missing or has another shape or dtype.
    """
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    restored = []
    for kp, leaf in leaves:
        name = prefix + jax.tree_util.keystr(kp)
        if name not in arrays:
            raise CheckpointError(path, f'missing array {name!r}')
        value = arrays[name]
        leaf = np.asarray(leaf)
        if value.shape != leaf.shape or value.dtype != leaf.dtype:
            raise CheckpointError(
                path, f'array {name!r} has shape {value.shape} {value.dtype}, '
                f'expected {leaf.shape} {leaf.dtype}')
        restored.append(value)
    return jax.tree_util.tree_unflatten(treedef, restored)
