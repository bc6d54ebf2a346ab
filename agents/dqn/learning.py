"""DQN learner: one jitted gradient step on a replay batch; target copies outside."""

from typing import Dict, NamedTuple

import jax
import jax.numpy as jnp
import optax
import rlax

from agents.dqn import config as dqn_config
from agents.dqn import losses
from agents.dqn import networks as dqn_networks
from agents.dqn import replay


class TrainingState(NamedTuple):
    params: dict
    target_params: dict
    opt_state: optax.OptState
    num_sgd_steps: jax.Array  # int32 scalar.


def clip_each_by_norm(max_norm: float) -> optax.GradientTransformation:
    """Clips every gradient tensor to L2 norm `max_norm` separately.

    Baselines' `grad_norm_clipping` applies `tf.clip_by_norm` per variable, which is
    not `optax.clip_by_global_norm`.
    """

    def update_fn(updates, state, params=None):
        del params  # Unused.

        def clip(g):
            norm = jnp.linalg.norm(g)
            return g * (max_norm / jnp.maximum(norm, max_norm))

        return jax.tree.map(clip, updates), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update_fn)


class DQNLearner:
    """Holds the `TrainingState` and the jitted `sgd_step`."""

    def __init__(self, networks: dqn_networks.DQNNetworks, config: dqn_config.DQNConfig,
                 key: jax.Array):
        self._networks = networks
        self._config = config
        self._optimizer = optax.chain(
            clip_each_by_norm(config.grad_norm_clip),
            optax.adam(config.learning_rate, eps=config.adam_epsilon))
        params = dqn_networks.init_params(networks, key)
        self.state = TrainingState(params=params, target_params=params,
                                   opt_state=self._optimizer.init(params),
                                   num_sgd_steps=jnp.zeros((), jnp.int32))
        self.num_traces = 0  # Incremented each time `_sgd_step` is traced (tests).
        self._sgd_step = jax.jit(self._sgd_step_fn)

    def step(self, transitions: replay.Transitions) -> Dict[str, float]:
        """One gradient step in place; returns float metrics."""
        self.state, metrics = self._sgd_step(self.state, transitions)
        return metrics

    def update_target(self) -> None:
        self.state = self.state._replace(target_params=self.state.params)

    def loss(self, params, target_params, transitions: replay.Transitions):
        """Mean Huber TD error of a batch; returns (loss, td_errors)."""
        q_tm1 = self._networks.q.apply(params, transitions.features_tm1)
        q_t_value = self._networks.q.apply(target_params, transitions.features_t)
        if self._config.double_q:
            q_t_selector = self._networks.q.apply(params, transitions.features_t)
            td = jax.vmap(losses.masked_double_q_learning)(
                q_tm1, transitions.a_tm1, transitions.r_t, transitions.discount_t,
                q_t_value, q_t_selector, transitions.legal_t)
        else:
            td = jax.vmap(losses.masked_q_learning)(
                q_tm1, transitions.a_tm1, transitions.r_t, transitions.discount_t,
                q_t_value, transitions.legal_t)
        return jnp.mean(rlax.huber_loss(td, self._config.huber_delta)), td

    def _sgd_step_fn(self, state: TrainingState, transitions: replay.Transitions):
        self.num_traces += 1  # Python side effect: runs only while tracing.
        (loss, td), grads = jax.value_and_grad(self.loss, has_aux=True)(
            state.params, state.target_params, transitions)
        updates, opt_state = self._optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        metrics = {'loss': loss, 'mean_abs_td_error': jnp.mean(jnp.abs(td)),
                   'grad_norm': optax.tree.norm(grads)}
        return TrainingState(params, state.target_params, opt_state,
                             state.num_sgd_steps + 1), metrics
