"""What every launcher shares: output folders, resumable progress, CSV metrics and curves."""

import csv
import json
import os
import tempfile

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top


def write_json_atomically(path: str, payload) -> None:
    """Writes JSON to a temporary file beside `path`, then renames it over `path`."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=directory, prefix='.tmp-', suffix='.json')
    try:
        with os.fdopen(handle, 'w') as f:
            json.dump(payload, f, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def read_json(path: str):
    try:
        with open(path) as f:
            return json.load(f)
    except json.JSONDecodeError as e:
        raise ValueError(f'{path} is corrupt ({e}); delete it to start afresh') from e


def write_csv(path: str, rows) -> None:
    """Rewrites `path` with `rows` (dicts with the same keys), atomically."""
    if not rows:
        return
    directory = os.path.dirname(os.path.abspath(path))
    handle, temporary = tempfile.mkstemp(dir=directory, prefix='.tmp-', suffix='.csv')
    with os.fdopen(handle, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    os.replace(temporary, path)


def plot_curve(path: str, x, ys: dict, xlabel: str, title: str) -> None:
    """One PNG with a line per entry of `ys` against `x`."""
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
