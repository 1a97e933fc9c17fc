"""lyajax.categorical against numpy references: log-prob, entropy, KL, sampling, mode, errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import categorical as C
from lyajax import distributions as D


def np_log_softmax(x):
    x = np.asarray(x, np.float64)
    m = x.max(-1, keepdims=True)
    return x - m - np.log(np.exp(x - m).sum(-1, keepdims=True))


LOGITS = np.array([[0.3, -1.2, 2.0, 0.0, 0.5, -0.7], [5.0, 5.0, -3.0, 1.0, 0.0, 2.0]], np.float32)


def test_log_prob_matches_numpy_and_the_distributions_module():
    actions = np.array([2, 5], np.int32)
    want = np_log_softmax(LOGITS)[np.arange(2), actions]
    got = C.log_prob(jnp.asarray(actions), jnp.asarray(LOGITS))
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(
        np.asarray(got), np.asarray(D.categorical_log_prob(actions, LOGITS)), atol=1e-6
    )
    # probabilities of all actions sum to 1
    all_lp = np.stack([np.asarray(C.log_prob(jnp.full((2,), a), LOGITS)) for a in range(6)], -1)
    np.testing.assert_allclose(np.exp(all_lp).sum(-1), 1.0, rtol=1e-6)


def test_entropy_and_kl_match_numpy():
    lp = np_log_softmax(LOGITS)
    want = -(np.exp(lp) * lp).sum(-1)
    np.testing.assert_allclose(np.asarray(C.entropy(LOGITS)), want, rtol=1e-5)
    np.testing.assert_allclose(float(C.entropy(jnp.zeros(6))), np.log(6.0), rtol=1e-6)
    q = LOGITS[::-1]
    lq = np_log_softmax(q)
    want_kl = (np.exp(lp) * (lp - lq)).sum(-1)
    np.testing.assert_allclose(np.asarray(C.kl(LOGITS, q)), want_kl, rtol=1e-5, atol=1e-6)
    assert float(C.kl(LOGITS[0], LOGITS[0])) == pytest.approx(0.0, abs=1e-6)


def test_entropy_is_finite_with_masked_actions():
    logits = jnp.array([0.0, -jnp.inf, 1.0])
    p = np.exp([0.0, 1.0]) / np.exp([0.0, 1.0]).sum()
    assert float(C.entropy(logits)) == pytest.approx(float(-(p * np.log(p)).sum()), rel=1e-6)
    g = jax.grad(lambda x: C.entropy(x))(jnp.array([0.0, -1e9, 1.0]))
    assert np.all(np.isfinite(np.asarray(g)))


def test_sample_frequencies_and_mode():
    logits = jnp.log(jnp.array([0.1, 0.2, 0.7]))
    draws = jax.vmap(lambda k: C.sample(k, logits))(jax.random.split(jax.random.key(0), 20000))
    assert draws.dtype == jnp.int32 and draws.shape == (20000,)
    freq = np.bincount(np.asarray(draws), minlength=3) / 20000
    np.testing.assert_allclose(freq, [0.1, 0.2, 0.7], atol=0.015)
    assert int(C.mode(logits)) == 2 and C.mode(logits).dtype == jnp.int32
    np.testing.assert_array_equal(np.asarray(C.mode(LOGITS)), [2, 0])  # tie -> lowest index
    batch = C.sample(jax.random.key(1), jnp.asarray(LOGITS))
    assert batch.shape == (2,)


def test_log_prob_gradient_is_onehot_minus_probs():
    logits = jnp.asarray(LOGITS[0])
    g = jax.grad(lambda x: C.log_prob(jnp.int32(2), x))(logits)
    want = np.eye(6)[2] - np.exp(np_log_softmax(LOGITS[0]))
    np.testing.assert_allclose(np.asarray(g), want, atol=1e-6)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="integer index"):
        C.log_prob(jnp.float32(1.0), LOGITS[0])
    with pytest.raises(ValueError, match="action shape"):
        C.log_prob(jnp.zeros((3,), jnp.int32), LOGITS)
    with pytest.raises(ValueError, match="n >= 2"):
        C.entropy(jnp.zeros((4, 1)))
    with pytest.raises(ValueError, match="floating"):
        C.mode(jnp.zeros(3, jnp.int32))
