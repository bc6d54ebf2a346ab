"""Pure TRPO loss functions: GAE, surrogate, mean KL, CG and Fisher-vector products.

Sequence functions follow rlax: one sequence, no batch axis, time in the names
(`r_t` is the reward after acting at step t, `v_tm1` the value of the state acted in).
"""

from typing import Callable, Tuple

import chex
import jax
import jax.numpy as jnp

from agents.trpo import networks as trpo_networks

Array = chex.Array


def generalized_advantage_estimation(r_t: Array, discount_t: Array, lambda_: float,
                                     v_tm1: Array, v_t: Array, end_t: Array) -> Array:
    """GAE over a rollout that may hold several episodes.

    Schulman et al., "High-Dimensional Continuous Control Using Generalized Advantage
    Estimation" (2016). With ``delta_t = r_t + discount_t v_t - v_tm1`` it returns
    ``A_t = delta_t + discount_t * lambda * (1 - end_t) * A_{t+1}``.

    Why not `rlax.truncated_generalized_advantage_estimation`: it reads the
    bootstrap value of step t from the next step's state, which is wrong where an
    episode ends inside the batch: after a truncation (time limit) the next row is a
    new episode's first state, while the bootstrap must come from the truncated
    episode's final state. Here `v_t` is the value of each step's own successor, and
    `end_t` cuts the trace. On a sequence without ends the two agree (tested).

    Args:
      r_t: rewards, shape (T,).
      discount_t: gamma times the environment discount: 0 at a termination (no
        bootstrap), gamma at a truncation (bootstrap from the final state).
      lambda_: GAE mixing parameter.
      v_tm1: values of the states acted in, (T,).
      v_t: values of their successor states (the final state at an episode end), (T,).
      end_t: 1 where an episode (or the rollout segment) ends after step t, (T,).

    Returns:
      Advantages, shape (T,).
    """
    chex.assert_rank([r_t, discount_t, v_tm1, v_t, end_t], 1)
    chex.assert_equal_shape([r_t, discount_t, v_tm1, v_t, end_t])
    delta_t = r_t + discount_t * v_t - v_tm1
    trace_t = discount_t * lambda_ * (1.0 - end_t.astype(delta_t.dtype))

    def body(acc, xs):
        delta, trace = xs
        acc = delta + trace * acc
        return acc, acc

    _, advantage_t = jax.lax.scan(body, jnp.zeros((), delta_t.dtype), (delta_t, trace_t),
                                  reverse=True)
    return advantage_t


def surrogate(policy_apply: Callable, params, obs: Array, actions: Array,
              advantages: Array, old_log_prob: Array, entropy_coeff: float) -> Array:
    """Baselines' `optimgain`: mean(ratio * A) + entropy_coeff * mean entropy, to be maximized.

    Schulman et al., "Trust Region Policy Optimization" (2015), the importance-sampled surrogate.

    Args:
      policy_apply: `policy_apply(params, obs) -> (mean, log_std)` of a diagonal Gaussian.
      params: the policy parameters being evaluated.
      obs: the states acted in, shape (T, O).
      actions: the actions taken, (T, A).
      advantages: their advantages, (T,).
      old_log_prob: their log-probabilities under the policy that acted, (T,).
      entropy_coeff: weight of the mean entropy bonus.

    Returns:
      The surrogate gain, a scalar.
    """
    chex.assert_rank([obs, actions, advantages, old_log_prob], [2, 2, 1, 1])
    chex.assert_equal_shape_prefix([obs, actions, advantages, old_log_prob], 1)
    mean, log_std = policy_apply(params, obs)
    log_prob = trpo_networks.gaussian_log_prob(mean, log_std, actions)
    gain = jnp.mean(jnp.exp(log_prob - old_log_prob) * advantages)
    return gain + entropy_coeff * jnp.mean(trpo_networks.gaussian_entropy(log_std))


def mean_kl(policy_apply: Callable, params, obs: Array, old_mean: Array,
            old_log_std: Array) -> Array:
    """Mean over states of KL(pi_old || pi_params), the trust region's measure.

    Args:
      policy_apply: `policy_apply(params, obs) -> (mean, log_std)` of a diagonal Gaussian.
      params: the policy parameters being evaluated.
      obs: the states, shape (T, O).
      old_mean: the old policy's means at them, (T, A).
      old_log_std: the old policy's log standard deviations, (A,) or (T, A).

    Returns:
      The mean KL divergence, a scalar.
    """
    chex.assert_rank([obs, old_mean], 2)
    chex.assert_equal_shape_prefix([obs, old_mean], 1)
    mean, log_std = policy_apply(params, obs)
    return jnp.mean(trpo_networks.gaussian_kl(old_mean, old_log_std, mean, log_std))


def conjugate_gradient(matvec: Callable[[Array], Array], b: Array, num_iters: int,
                       residual_tol: float = 1e-10) -> Array:
    """Solves A x = b for symmetric positive definite A given only x -> A x.

    Baselines' `cg` (Shewchuk, "An Introduction to the Conjugate Gradient Method
    Without the Agonizing Pain", 1994): at most `num_iters` iterations, stopping early
    once the squared residual drops below `residual_tol`. A `lax.while_loop`, so it
    compiles once.

    Args:
      matvec: `x -> A x` for a symmetric positive definite A of shape (N, N).
      b: the right-hand side, (N,).
      num_iters: the most iterations to run.
      residual_tol: the squared residual norm at which to stop.

    Returns:
      The approximate solution x, (N,).
    """
    chex.assert_rank(b, 1)

    def cond(carry):
        i, _, _, _, rdotr = carry
        return (i < num_iters) & (rdotr >= residual_tol)

    def body(carry):
        i, x, r, p, rdotr = carry
        z = matvec(p)
        alpha = rdotr / jnp.dot(p, z)
        x = x + alpha * p
        r = r - alpha * z
        new_rdotr = jnp.dot(r, r)
        p = r + (new_rdotr / rdotr) * p
        return i + 1, x, r, p, new_rdotr

    init = (jnp.zeros((), jnp.int32), jnp.zeros_like(b), b, b, jnp.dot(b, b))
    _, x, _, _, _ = jax.lax.while_loop(cond, body, init)
    return x


def fisher_vector_product(kl_fn: Callable[[Array], Array], flat_params: Array,
                          vector: Array, damping: float) -> Array:
    """(F + damping I) v, with F the Hessian of the mean KL at `flat_params`.

    At the old parameters the Hessian of KL(pi_old || pi) is the Fisher information
    matrix, so F v is a Hessian-vector product: forward-mode jvp of reverse-mode grad,
    never forming F.

    Args:
      kl_fn: the mean KL as a function of the flat policy parameters.
      flat_params: the parameters at which F is taken, (N,).
      vector: v, (N,).
      damping: added to F's diagonal, so that conjugate gradient stays well conditioned.

    Returns:
      (F + damping I) v, (N,).
    """
    chex.assert_rank([flat_params, vector], 1)
    chex.assert_equal_shape([flat_params, vector])
    _, hvp = jax.jvp(jax.grad(kl_fn), (flat_params,), (vector,))
    return hvp + damping * vector


def line_search_acceptance(surrogate_gain: Array, kl: Array, surrogate_before: Array,
                           max_kl: float, kl_factor: float) -> Tuple[Array, Array]:
    """Baselines' line search rule over candidate steps ordered largest first.

    A candidate is accepted if its surrogate and KL are finite, KL <= kl_factor *
    max_kl, and the surrogate did not decrease; the first accepted one wins.

    Args:
      surrogate_gain: each candidate's surrogate, shape (K,).
      kl: each candidate's mean KL from the old policy, (K,).
      surrogate_before: the surrogate at the old parameters, a scalar.
      max_kl: the trust region's size.
      kl_factor: Baselines' slack on it (1.5).

    Returns:
      (index of the first accepted candidate, whether any was accepted).
    """
    chex.assert_rank([surrogate_gain, kl, surrogate_before], [1, 1, 0])
    chex.assert_equal_shape([surrogate_gain, kl])
    ok = (jnp.isfinite(surrogate_gain) & jnp.isfinite(kl) & (kl <= kl_factor * max_kl)
          & (surrogate_gain - surrogate_before >= 0))
    return jnp.argmax(ok), jnp.any(ok)
