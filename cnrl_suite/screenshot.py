"""A screenshot of a recording as rerun's viewer shows it, taken without a display.

rerun's native viewer runs headless (`ViewerClient.spawn(headless=True)`) and renders with wgpu, which
on a machine without a GPU needs a software Vulkan driver (Mesa's lavapipe: Debian's and Ubuntu's
`mesa-vulkan-drivers`). The viewer opens the recording with the recording's own blueprint, moves the time
cursor to the chosen step and saves what it painted.
"""

import glob
import os
import shutil
import socket
import sys
import tempfile
import time
from typing import Optional

VULKAN_DRIVER_FOLDERS = ('/usr/share/vulkan/icd.d', '/etc/vulkan/icd.d', '/usr/local/share/vulkan/icd.d')
MISSING_DRIVER = ('the headless rerun viewer needs a Vulkan driver and none is installed: on Debian or '
                  'Ubuntu, `apt-get install mesa-vulkan-drivers` (a software one, no GPU needed)')


def vulkan_drivers():
    """The Vulkan driver manifests installed on this machine (the loader's standard folders)."""
    return sorted(p for folder in VULKAN_DRIVER_FOLDERS for p in glob.glob(os.path.join(folder, '*.json')))


def viewer_executable() -> str:
    """The `rerun` viewer that came with this Python's rerun-sdk (else the one on PATH)."""
    beside = os.path.join(os.path.dirname(sys.executable), 'rerun')
    found = beside if os.path.exists(beside) else shutil.which('rerun')
    if not found:
        raise RuntimeError('no `rerun` viewer executable: install rerun-sdk in this environment')
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _timeline_range(state, timeline: str):
    for recording in state.recordings:
        for t in recording.timelines:
            if t.name == timeline:
                return t.start, t.end
    return None


def screenshot(recording: str, out: str, step: Optional[int] = None, timeline: str = 'step',
               load_timeout: float = 120.0, settle_seconds: float = 2.0) -> int:
    """Saves `out` (a PNG) of the viewer showing `recording` at `step` of `timeline` (the middle of the
    timeline if None); returns the step shown."""
    from rerun.experimental import ViewerClient  # pylint: disable=g-import-not-at-top

    if not os.path.isfile(recording):
        raise FileNotFoundError(f'no recording at {recording!r}')
    if not vulkan_drivers():
        raise RuntimeError(MISSING_DRIVER)
    os.environ.setdefault('WGPU_BACKEND', 'vulkan')  # Its GL fallback finds no render context headless.
    os.environ.setdefault('RUST_LOG', 'error')  # The viewer's start-up notes are not the user's concern.
    if not os.environ.get('XDG_RUNTIME_DIR'):  # Its window system asks for one, even headless.
        os.environ['XDG_RUNTIME_DIR'] = tempfile.mkdtemp(prefix='rerun-viewer-')
    client = ViewerClient.spawn(headless=True, port=_free_port(), executable_path=viewer_executable())
    try:
        client.open(os.path.abspath(recording))
        deadline = time.monotonic() + load_timeout
        while True:
            state = client.get_state()
            span = _timeline_range(state, timeline)
            if span is not None and not state.loading:
                break
            if time.monotonic() > deadline:
                raise TimeoutError(f'the viewer did not load {recording!r} (a `{timeline}` timeline) within '
                                   f'{load_timeout:.0f} s')
            time.sleep(0.5)
        first, last = span
        step = (first + last) // 2 if step is None else step
        if not first <= step <= last:
            raise ValueError(f'step {step} is outside the recording\'s {timeline} timeline [{first}, {last}]')
        client.set_time(timeline, sequence=step, play_state='paused')
        client.take_screenshot()  # A first paint at that step starts decoding its images;
        time.sleep(settle_seconds)  # the saved one shows them.
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        client.save_screenshot(os.path.abspath(out))
        return step
    finally:
        client.quit()
