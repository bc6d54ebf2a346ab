"""DQN losses on one transition (rlax style; callers vmap over the batch)."""

import chex
import jax.numpy as jnp
import rlax

Array = chex.Array

ILLEGAL_Q = -1e9  # Stands in for Q of illegal actions when choosing argmax/max.


def mask_illegal(q: Array, legal: Array) -> Array:
    """Q-values with illegal actions (legal == 0) pushed far below any legal one."""
    return jnp.where(legal > 0, q, ILLEGAL_Q)


def masked_double_q_learning(q_tm1: Array, a_tm1: Array, r_t: Array, discount_t: Array,
                             q_t_value: Array, q_t_selector: Array,
                             legal_t: Array) -> Array:
    """Double Q-learning TD error whose argmax at s_t ranges over legal actions only.

    van Hasselt et al., "Deep Reinforcement Learning with Double Q-learning" (2016).
    `target = r_t + discount_t * q_t_value[argmax_{a legal at s_t} q_t_selector[a]]`.
    `discount_t` is used as given: for SMDP transitions it is gamma**k (0 at a
    termination, where the mask of the final state does not matter).
    """
    chex.assert_rank([q_tm1, a_tm1, r_t, discount_t, q_t_value, q_t_selector, legal_t],
                     [1, 0, 0, 0, 1, 1, 1])
    return rlax.double_q_learning(q_tm1, a_tm1, r_t, discount_t, q_t_value,
                                  mask_illegal(q_t_selector, legal_t))


def masked_q_learning(q_tm1: Array, a_tm1: Array, r_t: Array, discount_t: Array,
                      q_t: Array, legal_t: Array) -> Array:
    """Q-learning TD error with the max at s_t over legal actions (no double-Q)."""
    chex.assert_rank([q_tm1, a_tm1, r_t, discount_t, q_t, legal_t], [1, 0, 0, 0, 1, 1])
    return rlax.q_learning(q_tm1, a_tm1, r_t, discount_t, mask_illegal(q_t, legal_t))
