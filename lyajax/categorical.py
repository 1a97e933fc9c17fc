"""Categorical policy distribution over ``n`` discrete actions, from unnormalised logits.

Functions act on one example (``logits [n]``, ``action []`` int32) and broadcast over leading
axes (``logits [..., n]``, ``action [...]``); vmap or batch at the call site. Actions are int32
indices ``0..n-1`` (the index an env with a ``Discrete(n)`` action space takes, e.g.
``pong-safe``'s ALE minimal action set). ``lyajax.distributions`` has the bare
``categorical_*`` functions; this module adds validation, ``mode``, ``probs`` and a
numerically safe entropy (``0 * log 0`` = 0 for logits of -inf).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _check_logits(logits: jax.Array) -> jax.Array:
    logits = jnp.asarray(logits)
    if logits.ndim < 1 or logits.shape[-1] < 2:
        raise ValueError(f"categorical: logits must be [..., n] with n >= 2, got {logits.shape}")
    if not jnp.issubdtype(logits.dtype, jnp.floating):
        raise ValueError(f"categorical: logits must be floating point, got {logits.dtype}")
    return logits


def _check_action(action: jax.Array, logits: jax.Array) -> jax.Array:
    action = jnp.asarray(action)
    if not jnp.issubdtype(action.dtype, jnp.integer):
        raise ValueError(
            f"categorical: action must be an integer index, got dtype {action.dtype} "
            "(a continuous action given to a discrete policy?)"
        )
    if action.shape != logits.shape[:-1]:
        raise ValueError(
            f"categorical: action shape {action.shape} must equal logits shape without the "
            f"last axis {logits.shape[:-1]}"
        )
    return action.astype(jnp.int32)


def log_probs(logits: jax.Array) -> jax.Array:
    """Normalised log-probabilities ``[..., n]`` (log-softmax)."""
    return jax.nn.log_softmax(_check_logits(logits), axis=-1)


def probs(logits: jax.Array) -> jax.Array:
    """Probabilities ``[..., n]`` (softmax)."""
    return jax.nn.softmax(_check_logits(logits), axis=-1)


def log_prob(action: jax.Array, logits: jax.Array) -> jax.Array:
    """log π(a) ``[...]`` of int32 ``action`` ``[...]`` under ``logits`` ``[..., n]``."""
    logits = _check_logits(logits)
    action = _check_action(action, logits)
    logp = jax.nn.log_softmax(logits, axis=-1)
    return jnp.take_along_axis(logp, action[..., None], axis=-1)[..., 0]


def entropy(logits: jax.Array) -> jax.Array:
    """H(π) = -Σ p log p ``[...]``; terms with p = 0 count 0."""
    logp = log_probs(logits)
    p = jnp.exp(logp)
    return -jnp.sum(jnp.where(p > 0, p * logp, 0.0), axis=-1)


def kl(logits_p: jax.Array, logits_q: jax.Array) -> jax.Array:
    """KL(p || q) ``[...]`` of two categoricals given by logits."""
    lp, lq = log_probs(logits_p), log_probs(logits_q)
    p = jnp.exp(lp)
    return jnp.sum(jnp.where(p > 0, p * (lp - lq), 0.0), axis=-1)


def sample(key: jax.Array, logits: jax.Array) -> jax.Array:
    """One int32 action per leading index, drawn from softmax(logits) (Gumbel-max)."""
    return jax.random.categorical(key, _check_logits(logits), axis=-1).astype(jnp.int32)


def mode(logits: jax.Array) -> jax.Array:
    """The most probable action (int32; the lowest index on ties): deterministic act."""
    return jnp.argmax(_check_logits(logits), axis=-1).astype(jnp.int32)
