"""Diagonal Gaussian, tanh-squashed Gaussian and categorical distributions.

Functions act on one example (``[act]``); vmap at the call site.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SAC-family clip (reference notes §1.0)
_LOG_2PI = jnp.log(2.0 * jnp.pi)


def clip_log_std(log_std: jax.Array) -> jax.Array:
    """Clip a log standard deviation to [-20, 2] as the original SAC-family code."""
    return jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)


# --- diagonal Gaussian -------------------------------------------------------------


def gaussian_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Sample ``mean + exp(log_std) * eps``."""
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)


def gaussian_log_prob(x: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Log density of a diagonal Gaussian, summed over the last axis."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * _LOG_2PI, axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    """Entropy of a diagonal Gaussian, summed over the last axis."""
    return jnp.sum(log_std + 0.5 * (1.0 + _LOG_2PI), axis=-1)


def gaussian_kl(mean_p, log_std_p, mean_q, log_std_q) -> jax.Array:
    """KL(p || q) of two diagonal Gaussians, summed over the last axis."""
    var_p, var_q = jnp.exp(2 * log_std_p), jnp.exp(2 * log_std_q)
    kl = log_std_q - log_std_p + (var_p + (mean_p - mean_q) ** 2) / (2 * var_q) - 0.5
    return jnp.sum(kl, axis=-1)


# --- tanh-squashed Gaussian ---------------------------------------------------------


def tanh_log_det_jacobian(u: jax.Array) -> jax.Array:
    """log |d tanh(u)/du| = 2 (log 2 - u - softplus(-2u)), summed over the last axis.

    Numerically exact for large |u| (no log(1 - tanh^2) cancellation).
    """
    return jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)


def tanh_gaussian_sample(
    key: jax.Array, mean: jax.Array, log_std: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Reparameterised sample ``a = tanh(u)``, ``u ~ N(mean, exp(log_std))``.

    Returns:
        ``(a, log_prob)`` with ``log_prob = log N(u) - log|det d tanh/du|``, computed
        from the pre-tanh ``u`` (no atanh of ``a``).
    """
    u = gaussian_sample(key, mean, log_std)
    return jnp.tanh(u), gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u)


def tanh_gaussian_mode(mean: jax.Array) -> jax.Array:
    """Deterministic action ``tanh(mean)``."""
    return jnp.tanh(mean)


# --- categorical --------------------------------------------------------------------


def categorical_sample(key: jax.Array, logits: jax.Array) -> jax.Array:
    return jax.random.categorical(key, logits)


def categorical_log_prob(action: jax.Array, logits: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(logits)
    return jnp.take_along_axis(logp, action[..., None].astype(jnp.int32), axis=-1)[..., 0]


def categorical_entropy(logits: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(logits)
    return -jnp.sum(jnp.exp(logp) * logp, axis=-1)


def categorical_kl(logits_p: jax.Array, logits_q: jax.Array) -> jax.Array:
    lp, lq = jax.nn.log_softmax(logits_p), jax.nn.log_softmax(logits_q)
    return jnp.sum(jnp.exp(lp) * (lp - lq), axis=-1)
