"""Where the MJCF files of the props and the arena, the shipped weights and recorded starts live."""

import os

PROJECT_DIR = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ASSETS_DIR = os.path.join(PROJECT_DIR, 'assets')


def asset_path(filename: str) -> str:
    """Returns the path of `filename` in `assets/`, raising if it is missing."""
    path = os.path.join(ASSETS_DIR, filename)
    if not os.path.exists(path):
        raise FileNotFoundError(f'asset {filename!r} not found in {ASSETS_DIR}')
    return path


def project_path(path: str) -> str:
    """`path` as given if it exists (or is absolute), else relative to the project's folder: shipped
    provenance names its files (`assets/starts/...`) from there, wherever a user runs from."""
    if os.path.isabs(path) or os.path.exists(path):
        return path
    in_project = os.path.join(PROJECT_DIR, path)
    return in_project if os.path.exists(in_project) else path
