"""Numpy forward passes of haiku MLPs, for cheap per-step acting.

A jitted haiku forward pass costs ~55 us per call on CPU for a 2x64 MLP, numpy ~4 us;
acting happens every environment step, so actors copy parameters into numpy once per
update and run the MLP here. The learner keeps using haiku, and tests check both agree.
"""

from typing import Callable, List, Mapping, Sequence, Tuple

import numpy as np

Layer = Tuple[np.ndarray, np.ndarray]  # (w: (in, out), b: (out,))


def layers_from_params(params: Mapping[str, Mapping[str, np.ndarray]],
                       names: Sequence[str]) -> List[Layer]:
    """Copies the named haiku `Linear` modules' (w, b) into float32 numpy, in order."""
    layers = []
    for name in names:
        if name not in params:
            raise ValueError(f'params lack module {name!r}; they have {sorted(params)!r}')
        layers.append((np.array(params[name]['w'], dtype=np.float32),
                       np.array(params[name]['b'], dtype=np.float32)))
    return layers


def mlp_forward(layers: Sequence[Layer], x: np.ndarray,
                activation: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """`activation` after every layer but the last, which stays linear."""
    for w, b in layers[:-1]:
        x = activation(x @ w + b)
    w, b = layers[-1]
    return x @ w + b


def relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)
