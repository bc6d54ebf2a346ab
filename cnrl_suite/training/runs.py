"""A resumable training run: one folder with its settings, progress, checkpoint, metrics and curve.

Both trainings (`train_concept`, `train_selector`) keep their state the same way: at every evaluation the
agent's checkpoint is written atomically, then `progress.json` (settings, counters, evaluations) and the
CSV tables. A run started again in the same folder with the same settings resumes from there; with other
settings it is refused, so that two experiments never mix in one folder.
"""

import csv
import dataclasses
import io
import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional

import numpy as np

from agents import checkpointing

# The success rate whose first evaluation a run reports (`env_steps_to_95`): the paper's 95%.
SUCCESS_TARGET = 0.95
# A selector's training budget in transitions (environment steps): the paper's 22,000.
SELECTOR_BUDGET = 22_000
PROGRESS_FILE = 'progress.json'
RESULT_FILE = 'result.json'
CURVE_FILE = 'learning_curve.png'


def write_json_atomically(path: str, payload) -> None:
    """Writes JSON to a temporary file beside `path`, then renames it over `path`."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    text = json.dumps(payload, indent=2).encode('utf-8')
    checkpointing.write_atomically(path, lambda f: f.write(text))


def read_json(path: str):
    """The JSON at `path`; a corrupt file raises ValueError saying so."""
    try:
        with open(path) as f:
            return json.load(f)
    except json.JSONDecodeError as e:
        raise ValueError(f'{path} is corrupt ({e}); delete it to start afresh') from e


def write_csv(path: str, rows: List[Mapping[str, Any]]) -> None:
    """Rewrites `path` with `rows` (dicts with the same keys), atomically."""
    if not rows:
        return
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    data = buffer.getvalue().encode('utf-8')
    checkpointing.write_atomically(path, lambda f: f.write(data))


def plot_curve(path: str, x, ys: Dict[str, Iterable[float]], xlabel: str, title: str) -> None:
    """One PNG with a line per entry of `ys` against `x`."""
    import matplotlib  # pylint: disable=g-import-not-at-top
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
    figure, axis = plt.subplots(figsize=(6, 4))
    for label, y in ys.items():
        axis.plot(x, y, marker='o', markersize=3, label=label)
    axis.set_xlabel(xlabel)
    axis.set_title(title)
    axis.grid(alpha=0.3)
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def arrays_to_json(arrays: Mapping[str, np.ndarray]) -> dict:
    """Named numpy arrays as JSON: {name: [dtype, shape, flat values]} (a run's saved state)."""
    return {name: [np.asarray(a).dtype.str, list(np.shape(a)), np.asarray(a).ravel().tolist()]
            for name, a in arrays.items()}


def arrays_from_json(encoded: Mapping[str, list]) -> dict:
    """The arrays `arrays_to_json` encoded, bit for bit."""
    return {name: np.array(values, dtype=np.dtype(dtype)).reshape(shape)
            for name, (dtype, shape, values) in encoded.items()}


def changed_fields(config, base) -> dict:
    """The fields of dataclass `config` whose values differ from `base`'s, as a run's settings name them."""
    base_values = checkpointing.config_to_dict(base)
    return {name: value for name, value in checkpointing.config_to_dict(config).items()
            if value != base_values[name]}


def result_json(result, left_out=()) -> dict:
    """A training result dataclass as its `result.json`: the run's settings, then every figure but the
    evaluations (in `progress.json`), the checkpoint's path and the fields in `left_out`."""
    figures = dataclasses.asdict(result)
    for name in ('settings', 'evaluations', 'checkpoint', *left_out):
        del figures[name]
    return dict(result.settings, **figures)


def first_evaluation_reaching(evaluations, rate: float, keys=('env_steps', 'updates')):
    """`keys` of the first evaluation whose success rate is `rate` or better, or None."""
    for evaluation in evaluations:
        if evaluation['success_rate'] >= rate:
            return {key: evaluation[key] for key in keys}
    return None


class ResumableRun:
    """A training run's folder.

    Args:
      directory: the run's folder, created at the first `save` (a run that fails before it leaves no
        folder behind).
      settings: what defines the run (JSON-serializable); a resume must match them.
      checkpoint_name: the agent checkpoint's file name in `directory`.
    """

    def __init__(self, directory: str, settings: dict, checkpoint_name: str):
        if os.path.exists(directory) and not os.path.isdir(directory):
            raise ValueError(f'{directory} is a file, not a run folder')
        self.directory = directory
        self.settings = settings
        self.checkpoint = self.path(checkpoint_name)
        self.progress_path = self.path(PROGRESS_FILE)

    def path(self, name: str) -> str:
        return os.path.join(self.directory, name)

    def load(self) -> Optional[dict]:
        """The progress of an earlier run in this folder, or None for a fresh start.

        Raises:
          ValueError: the folder holds a run with other settings.
        """
        if not os.path.exists(self.checkpoint):
            return None
        # The checkpoint holds the progress it was saved with, in the same atomic file; progress.json
        # is a copy to read, which a kill between the two writes can leave one evaluation behind.
        stored = checkpointing.run_state(self.checkpoint)
        if stored is None:  # Saved before checkpoints held their run's progress.
            if not os.path.exists(self.progress_path):
                return None
            stored = read_json(self.progress_path)
        if stored.get('settings') != json.loads(json.dumps(self.settings)):  # As stored: tuples as lists.
            raise ValueError(f'{self.directory} holds a run with {stored.get("settings")}, not '
                             f'{self.settings}; use another output folder')
        return stored

    def save(self, agent, progress: dict, tables: Mapping[str, List[dict]], also=()) -> None:
        """Checkpoints `agent` with `progress` (and into each file name in `also`), then writes a copy of
        `progress` and the CSV `tables` ({file name: rows}) to read."""
        os.makedirs(self.directory, exist_ok=True)
        agent.save(self.checkpoint, run_state=progress)
        for name in also:
            agent.save(self.path(name), run_state=progress)
        write_json_atomically(self.progress_path, progress)
        for name, rows in tables.items():
            write_csv(self.path(name), rows)
