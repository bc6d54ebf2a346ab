"""The README's "Use it from Python" example runs as written."""

import os
import re
import subprocess
import sys

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _python_example() -> str:
    with open(os.path.join(_REPO, 'README.md')) as f:
        readme = f.read()
    section = readme.split('## Use it from Python', 1)[1].split('\n## ', 1)[0]
    blocks = re.findall(r'```python\n(.*?)```', section, re.S)
    assert len(blocks) == 1, 'the section holds one example'
    return blocks[0]


def test_the_python_example_is_short_and_runs(tmp_path):
    example = _python_example()
    assert len(example.strip().splitlines()) <= 20
    result = subprocess.run([sys.executable, '-c', example], cwd=tmp_path, capture_output=True, text=True,
                            timeout=600, env=dict(os.environ, PYTHONPATH=_REPO))
    assert result.returncode == 0, result.stderr
    printed = result.stdout.splitlines()
    env_steps, rate = printed[0].split()
    assert int(env_steps) >= 600 and 0.0 <= float(rate) <= 1.0
    assert re.match(r'\d+/20 succeeded', printed[1]), printed[1]
    assert (tmp_path / 'runs' / 'readme-root' / 'dqn.npz').exists()


def test_the_readme_is_short_and_its_tables_are_readable():
    with open(os.path.join(_REPO, 'README.md')) as f:
        readme = f.read()
    assert len(readme.splitlines()) <= 250 and len(readme) <= 25_000
    cells = [cell for line in readme.splitlines() if line.startswith('|') for cell in line.split('|')]
    assert max(len(cell) for cell in cells) <= 300
    # Its wording is checked with every other tracked file's (tests/test_project_text.py).


def test_the_readme_links_only_to_files_that_exist():
    with open(os.path.join(_REPO, 'README.md')) as f:
        readme = f.read()
    for target in re.findall(r'\]\(([^)#]+)\)', readme):
        assert os.path.exists(os.path.join(_REPO, target)), target


def test_every_python_example_in_the_readme_runs(tmp_path):
    with open(os.path.join(_REPO, 'README.md')) as f:
        readme = f.read()
    use_it = _python_example()
    examples = [block for block in re.findall(r'```python\n(.*?)```', readme, re.S) if block != use_it]
    assert len(examples) >= 2  # Loading a task and running a network; the training example runs above.
    for example in examples:
        result = subprocess.run([sys.executable, '-c', example], cwd=tmp_path, capture_output=True,
                                text=True, timeout=600, env=dict(os.environ, PYTHONPATH=_REPO))
        assert result.returncode == 0, (example, result.stderr)
