"""A training run killed with SIGKILL at a random point after a checkpoint, then started again, writes
the checkpoint and metrics an uninterrupted run writes, bit for bit (timings aside), and its timings
cover every segment."""

import csv
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from agents import checkpointing

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_TRPO_RUN = '''
from agents.trpo import config as trpo_config
from cnrl_suite import training
if __name__ == '__main__':
    config = training.ConceptTrainingConfig('orient', steps=4096, workers=2, eval_every=2, eval_episodes=2,
                                            replay_failed_starts=0.3)
    training.train_concept(config, trpo_config.TRPOConfig(timesteps_per_batch=512), {out!r}, seed=3)
'''
_SELECTOR_RUN = '''
from agents.dqn import config as dqn_config
from cnrl_suite import training
if __name__ == '__main__':
    config = training.SelectorTrainingConfig(concepts='scripted', max_env_steps=1500, eval_every=2,
                                             eval_episodes=1)
    dqn = dqn_config.DQNConfig(learning_starts=100, epsilon_decay_steps=500, gradient_steps=2)
    training.train_selector(config, dqn, {out!r}, seed=4)
'''


def _run(script, out, kill_after=None):
    """Runs `script` writing into `out`; with `kill_after`, SIGKILLs it that many seconds after its
    first checkpoint appears. Returns the run state the checkpoint held at the kill, if killed."""
    path = os.path.join(out, 'script.py')
    os.makedirs(out, exist_ok=True)
    with open(path, 'w') as f:
        f.write(script.format(out=out))
    process = subprocess.Popen([sys.executable, path], cwd=_REPO, env=dict(os.environ, PYTHONPATH=_REPO),
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if kill_after is None:
        assert process.wait(timeout=600) == 0, process.stderr.read().decode()
        return None
    checkpoint = os.path.join(out, _checkpoint_name(out))
    while not os.path.exists(checkpoint):
        assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.02)
    time.sleep(kill_after)
    process.send_signal(signal.SIGKILL)
    process.wait()
    process.stderr.close()
    return checkpointing.run_state(checkpoint)


def _checkpoint_name(out):
    return 'trpo.npz' if out.endswith('trpo') else 'dqn.npz'


def _arrays(path):
    with np.load(path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files if name != '__header__'}


def _rows(path):
    with open(path) as f:
        return [{k: v for k, v in row.items() if not k.endswith('_seconds')} for row in csv.DictReader(f)]


@pytest.mark.parametrize('kind, script', [('trpo', _TRPO_RUN), ('dqn', _SELECTOR_RUN)])
def test_a_killed_run_resumes_to_the_uninterrupted_result(kind, script, tmp_path):
    whole, killed = str(tmp_path / f'whole-{kind}'), str(tmp_path / f'killed-{kind}')
    _run(script, whole)
    at_kill = _run(script, killed, kill_after=random.Random(kind).uniform(0.0, 1.5))
    _run(script, killed)

    checkpoint = _checkpoint_name(whole)
    expected, resumed = _arrays(os.path.join(whole, checkpoint)), _arrays(os.path.join(killed, checkpoint))
    assert sorted(expected) == sorted(resumed)
    different = [name for name in expected if not np.array_equal(expected[name], resumed[name])]
    assert not different
    for table in ('metrics.csv', 'evaluations.csv'):
        if os.path.exists(os.path.join(whole, table)):
            assert _rows(os.path.join(whole, table)) == _rows(os.path.join(killed, table))
    final = checkpointing.run_state(os.path.join(killed, checkpoint))
    assert final['wall_seconds'] > at_kill['wall_seconds']  # Both segments' time.
    if kind == 'trpo':
        assert len(final['commands']) == 2  # Started twice.
