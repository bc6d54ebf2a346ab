"""Shared test settings: headless rendering and quiet GLFW."""

import os
import sys
import warnings

import pytest

os.environ.setdefault('MUJOCO_GL', 'egl')
warnings.filterwarnings('ignore', message='.*DISPLAY environment variable.*')


_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'ray: uses the local Ray instance of the `ray_local` fixture (one per test process)')


@pytest.fixture
def ray_local():
    """A Ray instance on this machine only (2 CPUs), started for the first test that asks for it and
    shut down when the test process ends (`pytest_unconfigure`).

    Tests that use it are grouped on one pytest-xdist worker (`xdist_group('ray')`), so that one
    instance serves them all. Its workers import the project and the test helpers (`toy_envs`).
    """
    ray = pytest.importorskip('ray')
    if not ray.is_initialized():
        path = os.pathsep.join([_ROOT, os.path.join(_ROOT, 'tests', 'agents')])
        ray.init(address='local', num_cpus=2, include_dashboard=False, log_to_driver=False,
                 object_store_memory=256 * 1024 ** 2, logging_level='warning',
                 runtime_env={'env_vars': {'PYTHONPATH': path, 'MUJOCO_GL': 'egl'}})
    return ray


def pytest_unconfigure(config):
    del config  # Unused.
    ray = sys.modules.get('ray')
    if ray is not None and ray.is_initialized():
        ray.shutdown()
