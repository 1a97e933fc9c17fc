"""GAE and lambda-returns against a plain numpy loop, with terminals AND truncations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax.losses.gae import gae_advantages, gae_batch, lambda_returns


def numpy_gae(r, v, v_next, term, trunc, gamma, lam):
    """Reference written from Schulman et al. (2016), eq. (16), one step at a time."""
    t_len = len(r)
    adv = np.zeros(t_len)
    running = 0.0
    for t in reversed(range(t_len)):
        bootstrap = 0.0 if term[t] else v_next[t]
        delta = r[t] + gamma * bootstrap - v[t]
        if term[t] or trunc[t]:
            running = 0.0  # the next step belongs to another episode
        running = delta + gamma * lam * running
        adv[t] = running
    return adv


def _episode_data(seed, t_len=40):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=t_len)
    v = rng.normal(size=t_len)
    v_next = rng.normal(size=t_len)
    term = np.zeros(t_len)
    trunc = np.zeros(t_len)
    term[[i for i in (5, 17) if i < t_len]] = 1.0
    trunc[[i for i in (11, 30) if i < t_len]] = 1.0
    return r, v, v_next, term, trunc


@pytest.mark.parametrize("gamma,lam", [(0.99, 0.95), (0.9, 0.0), (1.0, 1.0), (0.5, 0.7)])
def test_gae_matches_numpy_loop(gamma, lam):
    r, v, v_next, term, trunc = _episode_data(0)
    ours = gae_advantages(r, v, v_next, term, trunc, gamma, lam)
    ref = numpy_gae(r, v, v_next, term, trunc, gamma, lam)
    np.testing.assert_allclose(np.asarray(ours), ref, rtol=1e-5, atol=1e-5)
    ret = lambda_returns(r, v, v_next, term, trunc, gamma, lam)
    np.testing.assert_allclose(np.asarray(ret), ref + v, rtol=1e-5, atol=1e-5)


def test_terminal_does_not_bootstrap_but_truncation_does():
    r = np.array([1.0, 1.0])
    v = np.array([0.0, 0.0])
    v_next = np.array([10.0, 10.0])
    term_adv = gae_advantages(r, v, v_next, np.array([0.0, 1.0]), np.zeros(2), 0.9, 1.0)
    trunc_adv = gae_advantages(r, v, v_next, np.zeros(2), np.array([0.0, 1.0]), 0.9, 1.0)
    # terminal at t=1: A_1 = r = 1, A_0 = delta_0 + 0.9 A_1 = (1 + 9) + 0.9
    np.testing.assert_allclose(np.asarray(term_adv), [10.9, 1.0], rtol=1e-6)
    # truncation at t=1: A_1 = 1 + 0.9 * 10 = 10
    np.testing.assert_allclose(np.asarray(trunc_adv), [10.0 + 0.9 * 10.0, 10.0], rtol=1e-6)


def test_lambda_one_is_discounted_return_and_lambda_zero_is_td_target():
    r, v, v_next, _, _ = _episode_data(1, t_len=6)
    v_next[:-1] = v[1:]  # consistent critic along one episode: V(s_{t+1}) = values[t + 1]
    term = np.array([0, 0, 0, 0, 0, 1.0])
    none = np.zeros(6)
    mc = np.asarray(lambda_returns(r, v, v_next, term, none, 0.9, 1.0))
    disc = [sum(0.9**k * r[t + k] for k in range(6 - t)) for t in range(6)]
    np.testing.assert_allclose(mc, disc, rtol=1e-5, atol=1e-5)
    td = np.asarray(lambda_returns(r, v, v_next, term, none, 0.9, 0.0))
    np.testing.assert_allclose(td, r + 0.9 * (1 - term) * v_next, rtol=1e-5, atol=1e-5)


def test_batch_is_vmap_over_env_axis_and_jit_invariant():
    cols = [_episode_data(s, 12) for s in range(3)]
    stack = [np.stack([c[i] for c in cols], axis=1) for i in range(5)]  # [T, N]
    adv, ret = jax.jit(gae_batch)(*stack, 0.99, 0.95)
    assert adv.shape == (12, 3) and adv.dtype == jnp.float32
    for n, c in enumerate(cols):
        np.testing.assert_allclose(np.asarray(adv[:, n]), numpy_gae(*c, 0.99, 0.95), atol=1e-5)
    np.testing.assert_allclose(np.asarray(ret), np.asarray(adv) + stack[1], atol=1e-5)
