"""The project's text speaks of the code, not of how it was developed: dates are commits or versions."""

import os
import re
import subprocess

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_DEVELOPMENT_WORDS = re.compile(r'\b(sessions?|issues?|tickets?|sprints?)\b', re.I)


def _project_text_files():
    tracked = subprocess.run(['git', 'ls-files'], cwd=_REPO, capture_output=True, text=True, check=True)
    files = [p for p in tracked.stdout.splitlines()
             if p.endswith(('.py', '.md', '.cfg', '.toml', '.json')) or p.startswith('.ci/')]
    return [p for p in files if p != os.path.relpath(__file__, _REPO)]


def test_no_tracked_file_speaks_of_how_the_project_was_developed():
    files = _project_text_files()
    assert 'README.md' in files and any(p.startswith('docs/') for p in files)
    found = []
    for path in files:
        with open(os.path.join(_REPO, path), errors='replace') as f:
            found += ['%s:%d: %s' % (path, n, line.strip()) for n, line in enumerate(f, 1)
                      if _DEVELOPMENT_WORDS.search(line)]
    assert not found, '\n'.join(found)
