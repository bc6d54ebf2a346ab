"""`launch.screenshot_timeline`: its checks everywhere, its screenshot where a Vulkan driver is installed."""

import numpy as np
from PIL import Image
import pytest

from cnrl_suite import library
from cnrl_suite import screenshot
from cnrl_suite import timeline
from launch import screenshot_timeline


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('screenshot') / 'episode.rrd')
    timeline.record_episodes(library.build('multilevel', 'scripted'), seed=1, out=path, camera='front')
    return path


def test_refuses_an_output_that_is_not_a_png(recording, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        screenshot_timeline.main([recording, '--out', str(tmp_path / 'shot.jpg')])
    assert exit_info.value.code == 2
    assert '--out must be a .png file' in capsys.readouterr().err


def test_refuses_a_missing_recording(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        screenshot_timeline.main([str(tmp_path / 'none.rrd'), '--out', str(tmp_path / 'shot.png')])
    assert exit_info.value.code == 2
    assert 'no file' in capsys.readouterr().err


def test_says_which_package_it_needs_without_a_vulkan_driver(recording, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(screenshot, 'vulkan_drivers', lambda: [])
    with pytest.raises(SystemExit) as exit_info:
        screenshot_timeline.main([recording, '--out', str(tmp_path / 'shot.png')])
    assert exit_info.value.code == 1
    assert 'apt-get install mesa-vulkan-drivers' in capsys.readouterr().err
    assert not (tmp_path / 'shot.png').exists()


@pytest.mark.skipif(not screenshot.vulkan_drivers(), reason='needs a Vulkan driver (mesa-vulkan-drivers)')
def test_saves_the_viewer_at_a_step(recording, tmp_path, capsys):
    out = tmp_path / 'shot.png'
    screenshot_timeline.main([recording, '--out', str(out), '--step', '40'])
    assert 'at step 40' in capsys.readouterr().out
    pixels = np.asarray(Image.open(out).convert('RGB'), dtype=np.float64)
    assert pixels.shape == (1080, 1920, 3)
    assert pixels.std() > 20  # Views were painted, not a blank window.
    with pytest.raises(ValueError, match='outside the recording'):
        screenshot.screenshot(recording, str(tmp_path / 'late.png'), step=10_000)
