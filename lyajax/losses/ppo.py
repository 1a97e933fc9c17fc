"""PPO losses: the clipped surrogate (thesis eq. 4-11) and the clipped value loss.

All functions take ``[B]`` arrays (one minibatch) and return scalar means, so a loss is
``jax.grad``-able directly. Stop-gradients on behaviour quantities (old log-probs, old
values, advantages, targets) are applied here explicitly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def ratio(log_prob: jax.Array, old_log_prob: jax.Array) -> jax.Array:
    """Importance ratio ``r(theta) = pi_theta(a|s) / pi_theta_old(a|s)`` (thesis §4-2-1).

    Gradient flows through ``log_prob`` only.
    """
    return jnp.exp(log_prob - jax.lax.stop_gradient(old_log_prob))


def clipped_surrogate(
    r: jax.Array, advantages: jax.Array, clip_eps: jax.Array | float
) -> jax.Array:
    """Per-sample ``J_clip = min(r A, clip(r, 1 - eps, 1 + eps) A)`` (thesis eq. 4-11).

    The thesis calls the clip range delta in [0, 1); here ``clip_eps``.

    Args:
        r: ``[B]`` importance ratios.
        advantages: ``[B]`` advantage estimates (stop-gradient applied).
        clip_eps: clip range epsilon.

    Returns:
        ``[B]`` surrogate values (to be MAXIMISED).
    """
    adv = jax.lax.stop_gradient(advantages)
    return jnp.minimum(r * adv, jnp.clip(r, 1.0 - clip_eps, 1.0 + clip_eps) * adv)


def policy_loss(
    log_prob: jax.Array, old_log_prob: jax.Array, advantages: jax.Array, clip_eps
) -> tuple[jax.Array, dict]:
    """``-mean(J_clip)`` plus diagnostics (clip fraction, approximate KL).

    Returns:
        ``(loss, {"train/clip_fraction", "train/approx_kl"})``; the KL estimate is
        ``mean((r - 1) - log r)`` (non-negative, Schulman's k3).
    """
    r = ratio(log_prob, old_log_prob)
    loss = -jnp.mean(clipped_surrogate(r, advantages, clip_eps))
    log_r = jax.lax.stop_gradient(log_prob - old_log_prob)
    diag = {
        "train/clip_fraction": jnp.mean((jnp.abs(r - 1.0) > clip_eps).astype(jnp.float32)),
        "train/approx_kl": jnp.mean(jnp.expm1(log_r) - log_r),
    }
    return loss, diag


def value_loss(
    pred: jax.Array,
    old_pred: jax.Array,
    targets: jax.Array,
    clip_eps,
    clip: bool = True,
) -> jax.Array:
    """Value regression ``0.5 * mean((V - R)^2)``, optionally PPO2-clipped.

    The thesis (Algorithm 4) fits ``0.5 (V(s) - R_t)^2``; OpenAI baselines PPO2, whose
    defaults the thesis adopts (§5-3-1), clips the prediction around its old value:
    ``0.5 * mean(max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2))``
    (``clip=True``, reference notes §1.6).

    Args:
        pred: ``[B]`` current predictions.
        old_pred: ``[B]`` predictions at collection time.
        targets: ``[B]`` regression targets (stop-gradient applied).
        clip_eps: the PPO clip range, reused for the value clip.
        clip: static; clip as baselines (True) or plain MSE (False).
    """
    targets = jax.lax.stop_gradient(targets)
    err = jnp.square(pred - targets)
    if not clip:
        return 0.5 * jnp.mean(err)
    old_pred = jax.lax.stop_gradient(old_pred)
    clipped = old_pred + jnp.clip(pred - old_pred, -clip_eps, clip_eps)
    return 0.5 * jnp.mean(jnp.maximum(err, jnp.square(clipped - targets)))


def normalize(x: jax.Array, eps: float = 1e-8) -> jax.Array:
    """``(x - mean) / (std + eps)`` over the minibatch (baselines PPO2 advantage norm)."""
    return (x - jnp.mean(x)) / (jnp.std(x) + eps)
