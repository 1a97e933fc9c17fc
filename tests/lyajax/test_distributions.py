"""Distributions against closed forms and numerical references."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import distributions as D


def test_gaussian_log_prob_matches_scipy_formula():
    x = jnp.array([0.3, -1.2])
    mean = jnp.array([0.1, 0.5])
    log_std = jnp.array([-0.5, 0.2])
    std = np.exp(np.asarray(log_std))
    ref = np.sum(
        -0.5 * ((np.asarray(x) - np.asarray(mean)) / std) ** 2
        - np.log(std)
        - 0.5 * np.log(2 * np.pi)
    )
    np.testing.assert_allclose(D.gaussian_log_prob(x, mean, log_std), ref, rtol=1e-6)


def test_tanh_log_det_is_exact_and_stable():
    u = jnp.array([-30.0, -2.0, 0.0, 0.7, 25.0])
    naive = np.log(1.0 - np.tanh(np.asarray(u, np.float64)) ** 2 + 1e-300)
    ours = jax.vmap(lambda v: D.tanh_log_det_jacobian(v[None]))(u)
    # exact where float64 is still accurate, finite everywhere
    np.testing.assert_allclose(ours[1:4], naive[1:4], rtol=1e-5)
    assert np.all(np.isfinite(np.asarray(ours)))
    np.testing.assert_allclose(ours[0], -2 * 30 + 2 * np.log(2), rtol=1e-5)


def test_tanh_gaussian_log_prob_integrates_to_one():
    # 1-D density of a = tanh(u) on a fine grid must integrate to 1.
    mean, log_std = jnp.array([0.4]), jnp.array([-0.3])
    a = jnp.linspace(-0.9999, 0.9999, 200001)
    u = jnp.arctanh(a)
    logp = jax.vmap(
        lambda ui: D.gaussian_log_prob(ui[None], mean, log_std) - D.tanh_log_det_jacobian(ui[None])
    )(u)
    total = np.trapezoid(np.exp(np.asarray(logp)), np.asarray(a))
    assert abs(total - 1.0) < 2e-3


def test_tanh_gaussian_sample_log_prob_consistent():
    key = jax.random.key(0)
    mean, log_std = jnp.array([0.2, -0.1]), jnp.array([-1.0, 0.5])
    a, logp = D.tanh_gaussian_sample(key, mean, log_std)
    u = D.gaussian_sample(key, mean, log_std)
    np.testing.assert_allclose(a, jnp.tanh(u), rtol=1e-6)
    ref = D.gaussian_log_prob(u, mean, log_std) - jnp.sum(jnp.log(1 - jnp.tanh(u) ** 2))
    np.testing.assert_allclose(logp, ref, rtol=1e-4)


def test_clip_log_std_bounds():
    np.testing.assert_array_equal(
        D.clip_log_std(jnp.array([-50.0, 0.0, 9.0])), jnp.array([-20.0, 0.0, 2.0])
    )


def test_gaussian_kl_and_entropy():
    m1, s1 = jnp.array([0.0]), jnp.array([0.0])
    m2, s2 = jnp.array([1.0]), jnp.log(jnp.array([2.0]))
    ref = np.log(2.0) + (1 + 1) / (2 * 4) - 0.5
    np.testing.assert_allclose(D.gaussian_kl(m1, s1, m2, s2), ref, rtol=1e-6)
    assert float(D.gaussian_kl(m1, s1, m1, s1)) == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(D.gaussian_entropy(s1), 0.5 * np.log(2 * np.pi * np.e), rtol=1e-6)


def test_categorical():
    logits = jnp.log(jnp.array([0.2, 0.3, 0.5]))
    np.testing.assert_allclose(D.categorical_log_prob(jnp.array(2), logits), np.log(0.5), rtol=1e-6)
    ent = -np.sum(np.array([0.2, 0.3, 0.5]) * np.log([0.2, 0.3, 0.5]))
    np.testing.assert_allclose(D.categorical_entropy(logits), ent, rtol=1e-6)
    assert float(D.categorical_kl(logits, logits)) == pytest.approx(0.0, abs=1e-7)
