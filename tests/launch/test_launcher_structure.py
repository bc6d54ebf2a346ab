"""Launchers stay thin: argument parsing and library calls, no long functions, no launcher importing
another (what two launchers share lives in the library or in `launch.common`)."""

import ast
import glob
import os

import pytest

_LAUNCH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), 'launch')
_LAUNCHERS = sorted(p for p in glob.glob(os.path.join(_LAUNCH, '*.py'))
                    if os.path.basename(p) not in ('__init__.py', 'common.py'))
MAX_FUNCTION_LINES = 50


def _tree(path):
    with open(path) as f:
        return ast.parse(f.read(), path)


def test_every_launcher_is_a_module_with_a_main():
    assert len(_LAUNCHERS) >= 12
    for path in _LAUNCHERS:
        names = {n.name for n in _tree(path).body if isinstance(n, ast.FunctionDef)}
        assert 'main' in names, path


@pytest.mark.parametrize('path', sorted(glob.glob(os.path.join(_LAUNCH, '*.py'))), ids=os.path.basename)
def test_no_function_in_launch_is_longer_than_50_lines(path):
    long = [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(_tree(path))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, long


@pytest.mark.parametrize('path', _LAUNCHERS, ids=os.path.basename)
def test_no_launcher_imports_another(path):
    launchers = {os.path.splitext(os.path.basename(p))[0] for p in _LAUNCHERS}
    imported = set()
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.ImportFrom) and node.module == 'launch':
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or '').startswith('launch.'):
            imported.add(node.module.split('.')[1])
        elif isinstance(node, ast.Import):
            imported |= {a.name.split('.')[1] for a in node.names if a.name.startswith('launch.')}
    assert not imported & launchers, imported & launchers
