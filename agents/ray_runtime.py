"""Connecting to Ray, the optional engine that runs rollouts, evaluations and sweeps beyond one process.

Ray is an extra (`pip install -e '.[ray]'`): everything works without it, and asking for it where it is
not installed says how to get it.
"""

import warnings
from typing import Optional

BACKENDS = ('local', 'ray')


def require_ray():
    """The `ray` module, or an ImportError that says how to install it."""
    try:
        import ray  # pylint: disable=import-outside-toplevel
    except ImportError as e:
        raise ImportError("the 'ray' backend needs Ray: pip install -e '.[ray]'") from e
    return ray


def check_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f'`backend` must be one of {BACKENDS}, got {backend!r}')
    return backend


def connect(address: Optional[str] = None):
    """Joins the Ray cluster at `address` ('auto': the one `ray start` runs here; 'HOST:PORT': a head
    node; None: `RAY_ADDRESS`, else a running local instance, else a new one on this machine), unless
    this process is connected already. Returns the `ray` module."""
    ray = require_ray()
    if not ray.is_initialized():
        with warnings.catch_warnings():
            # Ray starts its processes with fork and exec, which JAX's fork warning cannot tell from a fork.
            warnings.filterwarnings('ignore', message=r'os\.fork\(\) was called', category=RuntimeWarning)
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=True, logging_level='warning')
    return ray
