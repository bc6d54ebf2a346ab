"""Where the MJCF files of the props and the arena live."""

import os

ASSETS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                          'assets')


def asset_path(filename: str) -> str:
    """Returns the path of `filename` in `assets/`, raising if it is missing."""
    path = os.path.join(ASSETS_DIR, filename)
    if not os.path.exists(path):
        raise FileNotFoundError(f'asset {filename!r} not found in {ASSETS_DIR}')
    return path
