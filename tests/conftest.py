"""Shared test settings: headless rendering, quiet GLFW, the project compiled once, one JAX compilation
cache, one Ray instance."""

import compileall
import os
import sys
import warnings

import pytest

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

os.environ.setdefault('MUJOCO_GL', 'egl')
warnings.filterwarnings('ignore', message='.*DISPLAY environment variable.*')
# Every test process, and the launchers and Ray workers they start, compile the same agents' functions:
# JAX's persistent cache lets the first compilation serve them all (the same executables, so the same
# results). Set before JAX is imported, and inherited by subprocesses.
os.environ.setdefault('JAX_COMPILATION_CACHE_DIR', os.path.join(_ROOT, '.pytest_cache', 'jax'))
os.environ.setdefault('JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS', '0')
os.environ.setdefault('JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES', '0')


def pytest_configure(config):
    if not hasattr(config, 'workerinput'):  # The controller, once, before pytest-xdist's workers start.
        # Every launcher, worker and Ray process the tests start imports the project; where Python does not
        # write bytecode as it imports (PYTHONDONTWRITEBYTECODE), each would compile it from source again.
        for package in ('agents', 'cnrl_suite', 'launch', 'tasks'):
            compileall.compile_dir(os.path.join(_ROOT, package), quiet=1)
    config.addinivalue_line(
        'markers', 'ray: uses the local Ray instance of the `ray_local` fixture (one per test process)')
    config.addinivalue_line('markers', 'learning: an agent must learn a toy task from a fixed seed')


@pytest.fixture
def ray_local():
    """A Ray instance on this machine only (2 CPUs), started for the first test that asks for it and
    shut down after the last of the tests that run one after another with it (`pytest_runtest_teardown`),
    since its idle processes take a share of a core.

    Tests that use it are grouped on one pytest-xdist worker (`xdist_group('ray')`), so that one
    instance serves them all. Its workers import the project and the test helpers (`toy_envs`).
    """
    ray = pytest.importorskip('ray')
    if not ray.is_initialized():
        path = os.pathsep.join([_ROOT, os.path.join(_ROOT, 'tests', 'agents')])
        with warnings.catch_warnings():  # As `agents.ray_runtime.connect`: fork and exec is no fork.
            warnings.filterwarnings('ignore', message=r'os\.fork\(\) was called', category=RuntimeWarning)
            ray.init(address='local', num_cpus=2, include_dashboard=False, log_to_driver=False,
                     object_store_memory=256 * 1024 ** 2, logging_level='warning',
                     runtime_env={'env_vars': {'PYTHONPATH': path, 'MUJOCO_GL': 'egl'}})
    return ray


def _shutdown_ray():
    ray = sys.modules.get('ray')
    if ray is not None and ray.is_initialized():
        ray.shutdown()


@pytest.hookimpl(trylast=True)  # After the test's own fixtures are torn down.
def pytest_runtest_teardown(item, nextitem):
    if 'ray_local' in item.fixturenames and (nextitem is None or 'ray_local' not in nextitem.fixturenames):
        _shutdown_ray()


def pytest_unconfigure(config):
    del config  # Unused.
    _shutdown_ray()
