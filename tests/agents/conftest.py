"""Shared pytest setup for tests/agents: the `learning` marker and import paths."""

import os
import sys

_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if _ROOT not in sys.path:  # Make `agents` importable however pytest is started.
    sys.path.insert(0, _ROOT)


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'learning: trains an agent to a stated return within a stated budget '
        '(slow: minutes; deselect with -m "not learning")')
