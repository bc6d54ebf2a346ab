"""DQN losses on one transition (rlax style; callers vmap over the batch)."""

import chex
import jax.numpy as jnp
import rlax

Array = chex.Array

ILLEGAL_Q = -1e9  # Stands in for Q of illegal actions when choosing argmax/max.


def mask_illegal(q: Array, legal: Array) -> Array:
    """Q-values with illegal actions pushed far below any legal one, for an argmax or max over legal ones.

    Args:
      q: Q-values of one state, shape (A,).
      legal: 1 for each legal action, 0 for an illegal one, shape (A,).

    Returns:
      `q` where legal, `ILLEGAL_Q` elsewhere, shape (A,).
    """
    chex.assert_rank([q, legal], 1)
    chex.assert_equal_shape([q, legal])
    return jnp.where(legal > 0, q, ILLEGAL_Q)


def masked_double_q_learning(q_tm1: Array, a_tm1: Array, r_t: Array, discount_t: Array,
                             q_t_value: Array, q_t_selector: Array,
                             legal_t: Array) -> Array:
    """Double Q-learning TD error whose argmax at s_t ranges over legal actions only.

    van Hasselt et al., "Deep Reinforcement Learning with Double Q-learning" (2016).
    `target = r_t + discount_t * q_t_value[argmax_{a legal at s_t} q_t_selector[a]]`.

    Args:
      q_tm1: online Q-values at the state acted in, shape (A,).
      a_tm1: the action taken, an integer scalar.
      r_t: the reward after it, a scalar.
      discount_t: the discount as given: for SMDP transitions gamma**k after a k-step option, 0 at a
        termination (where the mask of the final state does not matter).
      q_t_value: target-network Q-values at the next state, which value the chosen action, (A,).
      q_t_selector: online Q-values at the next state, which choose it, (A,).
      legal_t: 1 for each action legal at the next state, (A,).

    Returns:
      The TD error `target - q_tm1[a_tm1]`, a scalar.
    """
    chex.assert_rank([q_tm1, a_tm1, r_t, discount_t, q_t_value, q_t_selector, legal_t],
                     [1, 0, 0, 0, 1, 1, 1])
    chex.assert_type([a_tm1, r_t, discount_t], [int, float, float])
    chex.assert_equal_shape([q_tm1, q_t_value, q_t_selector, legal_t])
    return rlax.double_q_learning(q_tm1, a_tm1, r_t, discount_t, q_t_value,
                                  mask_illegal(q_t_selector, legal_t))


def masked_q_learning(q_tm1: Array, a_tm1: Array, r_t: Array, discount_t: Array,
                      q_t: Array, legal_t: Array) -> Array:
    """Q-learning TD error with the max at s_t over legal actions only (no double-Q).

    Watkins and Dayan, "Q-learning" (1992): `target = r_t + discount_t * max_{a legal at s_t} q_t[a]`.

    Args:
      q_tm1: Q-values at the state acted in, shape (A,).
      a_tm1: the action taken, an integer scalar.
      r_t: the reward after it, a scalar.
      discount_t: the discount as given (gamma**k for a k-step option, 0 at a termination).
      q_t: target Q-values at the next state, (A,).
      legal_t: 1 for each action legal at the next state, (A,).

    Returns:
      The TD error `target - q_tm1[a_tm1]`, a scalar.
    """
    chex.assert_rank([q_tm1, a_tm1, r_t, discount_t, q_t, legal_t], [1, 0, 0, 0, 1, 1])
    chex.assert_type([a_tm1, r_t, discount_t], [int, float, float])
    chex.assert_equal_shape([q_tm1, q_t, legal_t])
    return rlax.q_learning(q_tm1, a_tm1, r_t, discount_t, mask_illegal(q_t, legal_t))
