"""What every launcher shares: output folders, resumable progress, CSV metrics and curves."""

import argparse
import ast
import csv
import io
import json
import os

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top

from agents import checkpointing  # pylint: disable=g-import-not-at-top


def parse_overrides(pairs) -> dict:
    """`['alpha_h=1.0', 'cylinder_radius=0.03']` as config overrides; values are Python literals."""
    overrides = {}
    for pair in pairs or ():
        key, sep, text = pair.partition('=')
        if not sep or not key:
            raise argparse.ArgumentTypeError(f'--set takes KEY=VALUE, got {pair!r}')
        try:
            overrides[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError) as e:
            raise argparse.ArgumentTypeError(f'--set {key}: {text!r} is not a Python literal') from e
    return overrides


def write_json_atomically(path: str, payload) -> None:
    """Writes JSON to a temporary file beside `path`, then renames it over `path`."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    text = json.dumps(payload, indent=2).encode('utf-8')
    checkpointing.write_atomically(path, lambda f: f.write(text))


def read_json(path: str):
    try:
        with open(path) as f:
            return json.load(f)
    except json.JSONDecodeError as e:
        raise ValueError(f'{path} is corrupt ({e}); delete it to start afresh') from e



def first_evaluation_reaching(evaluations, rate: float):
    """The samples and updates of the first `train_concept` evaluation at `rate` or better, or None."""
    for evaluation in evaluations:
        if evaluation['success_rate'] >= rate:
            return dict(env_steps=evaluation['env_steps'], updates=evaluation['updates'])
    return None

def load_progress(path: str, settings: dict, checkpoint: str):
    """The progress of an earlier run in the same folder, or None for a fresh start.

    Raises ValueError if the folder holds a run with other settings.
    """
    if not (os.path.exists(path) and os.path.exists(checkpoint)):
        return None
    stored = read_json(path)
    if stored.get('settings') != json.loads(json.dumps(settings)):  # As stored: tuples become lists.
        raise ValueError(f'{os.path.dirname(path)} holds a run with {stored.get("settings")}, not '
                         f'{settings}; use another --out')
    return stored


def write_csv(path: str, rows) -> None:
    """Rewrites `path` with `rows` (dicts with the same keys), atomically."""
    if not rows:
        return
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    data = buffer.getvalue().encode('utf-8')
    checkpointing.write_atomically(path, lambda f: f.write(data))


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
