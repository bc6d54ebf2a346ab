"""Acme-style JAX agents for CNRL Suite: TRPO for control concepts, DQN for selectors.

The shared pieces (interfaces, environment loop, checkpoints, observation handling,
running normalization) live at this level; each algorithm is a subpackage split one
concern per file (config, networks, losses, learning, actor, ...).
"""

import warnings

# pylint: disable=g-import-not-at-top,wrong-import-position

# rlax imports distrax, whose TensorFlow Probability backend reads an attribute JAX has deprecated: the
# warning is printed at import and says nothing of our calls. It is imported here, under a filter of
# its own, because dm_control's composer turns every DeprecationWarning on when it is imported.
with warnings.catch_warnings():
    warnings.filterwarnings('ignore', message='jax.core.pytype_aval_mappings is deprecated',
                            category=DeprecationWarning)
    import rlax  # pylint: disable=unused-import

from agents.core import Actor, EnvironmentSpec, Learner, Saveable, VariableSource
from agents.core import make_environment_spec
from agents.checkpointing import CheckpointError
from agents.environment_loop import Counter, EnvironmentLoop
from agents.observations import flatten_observation, observation_keys, observation_size
from agents.running_stats import RunningMeanStd
