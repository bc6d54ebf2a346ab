"""End-to-end: clone the scripted Lift from a few demonstrations, ship the clone, fine-tune it with TRPO
and ship that with its provenance."""

import json
import os
import subprocess
import sys

import pytest

from cnrl_suite import learned
from cnrl_suite.training import shipping

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(module, *args):
    return subprocess.run([sys.executable, '-m', module, *args], cwd=_REPO, check=True, capture_output=True,
                          text=True, timeout=600)


def test_clone_concept_learns_the_scripted_lift_and_fine_tunes(tmp_path):
    out = tmp_path / 'clone'
    args = ('--concept', 'lift', '--episodes', '10', '--seed', '0', '--out', str(out), '--like',
            'assets/weights/lift.npz', '--fit', 'policy_steps=300', '--fit', 'value_steps=100',
            '--eval-episodes', '5')
    cloned = _run('launch.clone_concept', *args)
    assert 'the scripted controller succeeded in' in cloned.stdout
    result = json.loads((out / 'clone.json').read_text())
    assert result['settings']['trpo_overrides']['scale_actions'] is True  # Taken from --like.
    assert result['overrides']['signed_finger_line'] is True
    assert result['demonstrations']['successful_episodes'] >= 5
    assert result['fit']['policy_mse_after'] < 0.05 * result['fit']['policy_mse_before']
    # A fresh policy's mean is near zero and lifts nothing; the clone lifts as the controller does.
    assert result['evaluation']['success_rate'] >= 0.8, result['evaluation']
    assert result['wall_seconds'] > 0 and (out / 'demonstrations.npz').exists()
    again = _run('launch.clone_concept', *args)  # Started again: the same demonstrations, the same clone.
    assert again.stdout == cloned.stdout

    shipped = tmp_path / 'clone-weights'  # The clone itself as a network's Lift.
    provenance = shipping.ship_clone(str(out), str(shipped))
    assert (shipped / 'lift.npz').read_bytes() == (out / 'clone.npz').read_bytes()
    assert json.loads((shipped / 'lift.json').read_text()) == provenance
    assert provenance['commands'] == result['commands'] and provenance['evaluation'] == result['evaluation']
    assert learned.trained_overrides(str(shipped), 'lift') == result['overrides']
    with pytest.raises(ValueError, match='holds no finished clone_concept run'):
        shipping.ship_clone(str(tmp_path), str(shipped))

    tuned = tmp_path / 'tuned'
    _run('launch.train_concept', '--concept', 'lift', '--steps', '1024', '--seed', '0', '--out', str(tuned),
         '--workers', '0', '--eval-episodes', '1', '--no-progress', '--init-from', str(out / 'clone.npz'),
         *sum((['--set', f'{k}={v!r}'] for k, v in result['overrides'].items()), []))
    dest = tmp_path / 'weights'
    _run('launch.ship_weights', '--run', str(tuned), '--episodes', '1', '--dest', str(dest))
    provenance = json.loads((dest / 'lift.json').read_text())
    assert provenance['init_from_provenance']['commands'] == result['commands']


@pytest.mark.parametrize('flags, message', [
    (('--trpo', 'max_kll=0.1'), 'unknown TRPOConfig fields'),
    (('--fit', 'policy_steps=-2'), 'policy_steps'),
    (('--handoff-concepts', 'mixed'), 'network_handoffs'),
])
def test_clone_concept_refuses_bad_flags(tmp_path, capsys, flags, message):
    from launch import clone_concept  # pylint: disable=g-import-not-at-top
    with pytest.raises(SystemExit) as exit_info:
        clone_concept.main(['--concept', 'lift', '--out', str(tmp_path / 'c'), *flags])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / 'c').exists()
