"""Tests for agents.trpo.losses and the Gaussian helpers in agents.trpo.networks."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import rlax
from jax.flatten_util import ravel_pytree

from agents.trpo import losses
from agents.trpo import networks



class TestGAE:


    # A 4-step rollout: t1 terminates, a new episode starts at t2 and is truncated
    # after t3 (bootstrap from its final state's value 4.0). gamma=0.9, lambda=0.5.
    r_t = np.array([1.0, 2.0, 0.0, 1.0], np.float32)
    discount_t = np.array([0.9, 0.0, 0.9, 0.9], np.float32)
    v_tm1 = np.array([0.5, 1.0, 2.0, 3.0], np.float32)
    v_t = np.array([1.0, 9.0, 3.0, 4.0], np.float32)  # 9.0: final state, must be unused.
    end_t = np.array([0.0, 1.0, 0.0, 1.0], np.float32)
    # deltas = [1 + .9*1 - .5, 2 - 1, .9*3 - 2, 1 + .9*4 - 3] = [1.4, 1.0, 0.7, 1.6]
    # A3 = 1.6; A2 = .7 + .45*1.6 = 1.42; A1 = 1.0 (episode end); A0 = 1.4 + .45*1.0
    expected = np.array([1.85, 1.0, 1.42, 1.6], np.float32)

    def test_hand_computed(self):
        advantages = losses.generalized_advantage_estimation(
            self.r_t, self.discount_t, 0.5, self.v_tm1, self.v_t, self.end_t)
        np.testing.assert_allclose(advantages, self.expected, rtol=1e-6)

    def test_jit_matches(self):
        fn = jax.jit(losses.generalized_advantage_estimation, static_argnums=2)
        np.testing.assert_allclose(
            fn(self.r_t, self.discount_t, 0.5, self.v_tm1, self.v_t, self.end_t),
            self.expected, rtol=1e-6)

    def test_matches_rlax_without_episode_ends(self):
        rng = np.random.default_rng(0)
        r_t = rng.normal(size=6).astype(np.float32)
        discount_t = np.full(6, 0.99, np.float32)
        values = rng.normal(size=7).astype(np.float32)
        end_t = np.zeros(6, np.float32)
        ours = losses.generalized_advantage_estimation(r_t, discount_t, 0.95, values[:-1],
                                                       values[1:], end_t)
        theirs = rlax.truncated_generalized_advantage_estimation(r_t, discount_t, 0.95,
                                                                  values)
        np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-6)


def test_conjugate_gradient_solves_random_spd_systems():
    rng = np.random.default_rng(1)
    for n in (3, 10):
        m = rng.normal(size=(n, n))
        a = (m @ m.T + 0.5 * np.eye(n)).astype(np.float32)
        b = rng.normal(size=n).astype(np.float32)
        solve = jax.jit(lambda b_: losses.conjugate_gradient(lambda v: a @ v, b_, 3 * n))
        x = solve(b)
        np.testing.assert_allclose(a @ x, b, atol=1e-4)
        np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-3, atol=1e-4)


def test_conjugate_gradient_stops_at_zero_residual():
    x = losses.conjugate_gradient(lambda v: 2.0 * v, jnp.zeros(4), 10)
    np.testing.assert_array_equal(x, np.zeros(4))  # No 0/0 NaNs.
    x = losses.conjugate_gradient(lambda v: 2.0 * v, jnp.ones(4), 10)
    np.testing.assert_allclose(x, 0.5 * np.ones(4), rtol=1e-6)  # Exact after one step.


def _tiny_policy():
    nets = networks.make_networks(observation_size=3, action_size=2, hidden_sizes=(4,))
    params = nets.policy.init(jax.random.PRNGKey(0), jnp.zeros((1, 3)))
    params = jax.tree.map(lambda x: x * 30.0 if x.ndim == 2 else x, params)  # Not ~linear.
    params['~']['log_std'] = jnp.array([0.3, -0.2])
    obs = jax.random.normal(jax.random.PRNGKey(1), (8, 3))
    return nets, params, obs


def test_fisher_vector_product_equals_explicit_fisher():
    nets, params, obs = _tiny_policy()
    flat, unravel = ravel_pytree(params)
    old_mean, old_log_std = nets.policy.apply(params, obs)

    def kl_fn(p):
        return losses.mean_kl(nets.policy.apply, unravel(p), obs, old_mean, old_log_std)

    v = jax.random.normal(jax.random.PRNGKey(2), flat.shape)
    damping = 0.01
    fvp = losses.fisher_vector_product(kl_fn, flat, v, damping)

    # 1. Hessian of the mean KL, formed explicitly.
    hessian = jax.hessian(kl_fn)(flat)
    np.testing.assert_allclose(fvp, hessian @ v + damping * v, rtol=1e-4, atol=1e-6)

    # 2. The Gaussian's analytic Fisher: J_mu^T diag(1/sigma^2) J_mu + 2 J_s^T J_s,
    #    averaged over states, independent of differentiating the KL.
    j_mean = jax.jacobian(lambda p: nets.policy.apply(unravel(p), obs)[0])(flat)
    j_log_std = jax.jacobian(lambda p: nets.policy.apply(unravel(p), obs)[1])(flat)
    precision = np.exp(-2.0 * np.asarray(old_log_std))  # (8, 2)
    fisher = (np.einsum('nap,na,naq->pq', j_mean, precision, j_mean)
              + 2.0 * np.einsum('nap,naq->pq', j_log_std, j_log_std)) / obs.shape[0]
    np.testing.assert_allclose(fvp, fisher @ v + damping * v, rtol=1e-4, atol=1e-5)


def test_gaussian_helpers_closed_forms():
    mean0, log_std0 = jnp.array([[0.0, 1.0]]), jnp.array([[0.0, math.log(2.0)]])
    mean1, log_std1 = jnp.array([[1.0, 1.0]]), jnp.array([[0.0, 0.0]])
    # KL per dim: log(s1/s0) + (s0^2 + (m0-m1)^2) / (2 s1^2) - 1/2.
    expected_kl = (0 + (1 + 1) / 2 - 0.5) + (-math.log(2.0) + 4 / 2 - 0.5)
    np.testing.assert_allclose(networks.gaussian_kl(mean0, log_std0, mean1, log_std1),
                               [expected_kl], rtol=1e-6)
    np.testing.assert_allclose(networks.gaussian_kl(mean0, log_std0, mean0, log_std0), [0.0],
                               atol=1e-7)
    x = jnp.array([[0.5, 2.0]])
    expected_lp = (-0.5 * 0.25 - 0.5 * math.log(2 * math.pi)
                   - 0.5 * 0.25 - math.log(2.0) - 0.5 * math.log(2 * math.pi))
    np.testing.assert_allclose(networks.gaussian_log_prob(mean0, log_std0, x), [expected_lp],
                               rtol=1e-6)
    np.testing.assert_allclose(networks.gaussian_entropy(log_std0),
                               [math.log(2.0) + math.log(2 * math.pi * math.e)], rtol=1e-6)


def test_line_search_acceptance_picks_first_acceptable():
    gains = jnp.array([5.0, jnp.nan, 0.2, 0.3, -1.0])
    kls = jnp.array([0.5, 0.001, 0.012, 0.001, 0.0])
    index, accepted = losses.line_search_acceptance(gains, kls, 0.1, 0.01, 1.5)
    assert bool(accepted) and int(index) == 2  # KL too big, NaN, then ok.
    _, accepted = losses.line_search_acceptance(gains, kls, 10.0, 0.01, 1.5)
    assert not bool(accepted)


def test_surrogate_entropy_bonus_adds_coeff_times_mean_entropy():
    # A fixed policy, one mean and log-std in every state: the acted log-prob equals the old one and
    # the gain is mean(A). The bonus adds coeff * entropy; its gradient on each log-std is coeff.
    log_std = jnp.array([-1.0, -2.5])

    def policy_apply(params, obs):
        return jnp.zeros((obs.shape[0], 2)), jnp.broadcast_to(params, (obs.shape[0], 2))

    obs = jnp.zeros((3, 1))
    actions = jnp.array([[0.1, -0.2], [0.0, 0.3], [-0.4, 0.05]])
    advantages = jnp.array([1.0, -2.0, 4.0])
    old_log_prob = networks.gaussian_log_prob(*policy_apply(log_std, obs), actions)

    def surrogate(params, advantages, coeff):
        return losses.surrogate(policy_apply, params, obs, actions, advantages, old_log_prob, coeff)

    gain = surrogate(log_std, advantages, 0.0)
    np.testing.assert_allclose(gain, 1.0, rtol=1e-6)
    entropy = -3.5 + math.log(2 * math.pi * math.e)
    np.testing.assert_allclose(surrogate(log_std, advantages, 0.01) - gain, 0.01 * entropy,
                               rtol=1e-5)
    bonus_grad = jax.grad(surrogate)(log_std, jnp.zeros(3), 0.01)
    np.testing.assert_allclose(bonus_grad, [0.01, 0.01], rtol=1e-5)
