"""Losses of the adaptive scalars: the SAC temperature and the Lagrange multiplier.

Shared by SAC, LAC, LSAC, SSAC and LDDPG. Both scalars are learned in log space (notes
§1.0): ``alpha = exp(log_alpha)``, ``lagrange_multiplier = exp(log_lagrange)``.

Wind-up. The original code clips the VALUE ``exp(log lambda)`` to [lo, hi] but lets the
variable ``log lambda`` integrate beyond the clip (notes §1.0 "Lagrange multiplier"), so
lambda can stay pinned at its bound long after the constraint flips. Here the VARIABLE
is projected after every optimiser step (:func:`project_log_multiplier`): ``log lambda``
stays in ``[log(max(lo, LOG_FLOOR_VALUE)), log(hi)]``, so the first step against the bound
moves lambda away from it. Thesis Algorithm 2 writes the update as projected ascent on
lambda itself, ``lambda <- max(0, lambda + a_lambda L_lambda)``; the log-space form of
eq. (4-7) with projection is what is implemented (both are projected ascent on the same
objective; the log form keeps lambda > 0 and scale-free steps, as in the code).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

LOG_FLOOR_VALUE = 1e-8
"""Smallest multiplier value the projection allows for a lower bound of 0 (log space
cannot reach 0; at lr 1e-4 it takes ~1.8e5 Adam steps to travel from 1 to 1e-8)."""


def temperature_loss(
    log_alpha: jax.Array, log_prob: jax.Array, target_entropy: jax.Array
) -> jax.Array:
    """Thesis eq. (4-6): ``J(beta) = E[-beta (log pi(a|s) + H_t)]``, optimised in log beta.

    As in the original code (notes §1.0 "Temperature") and Haarnoja et al.'s reference
    SAC, the loss is ``-mean(log_alpha * stopgrad(log_pi + H_t))``: it has the gradient
    sign of eq. (4-6) (alpha grows when the entropy ``-log_pi`` is below ``H_t``) with a
    scale-free step in log space.

    Args:
        log_alpha: ``[]`` trainable log temperature.
        log_prob: ``[B]`` log pi(a|s) of fresh policy samples (gradient stopped here).
        target_entropy: ``[]`` H_t (Tables 5-2/5-3, e.g. -1 for CartPole).

    Returns:
        ``[]`` loss.
    """
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(log_prob + target_entropy))


def lagrange_loss(log_lagrange: jax.Array, delta: jax.Array) -> jax.Array:
    """Thesis eq. (4-7): ``J(lambda) = -lambda * Delta``, optimised in log lambda.

    Implemented as ``-log_lagrange * stopgrad(Delta)`` (notes §1.0): gradient descent on
    it raises lambda while the Lyapunov decrease condition is violated (Delta > 0).

    Args:
        log_lagrange: ``[]`` trainable log multiplier.
        delta: ``[]`` (or ``[B]``, averaged) constraint value, e.g. the batch mean of
            ``L(s', a') - L(s, a) + alpha3 c`` (eq. 4-1).

    Returns:
        ``[]`` loss.
    """
    return -log_lagrange * jax.lax.stop_gradient(jnp.mean(delta))


def project_log_multiplier(log_value: jax.Array, lo: jax.Array, hi: jax.Array) -> jax.Array:
    """Clip the log-space VARIABLE so that ``exp(log_value)`` lies in ``[lo, hi]``.

    Applied after every optimiser step: this is what removes the code's wind-up (module
    docstring). ``lo = 0`` maps to ``LOG_FLOOR_VALUE``.

    Args:
        log_value: ``[]`` log multiplier after the optimiser step.
        lo: ``[]`` lower bound of the multiplier value (thesis §5-6-1 LAC: 0).
        hi: ``[]`` upper bound (thesis §5-6-1 LAC: 1).
    """
    lo_log = jnp.log(jnp.maximum(lo, LOG_FLOOR_VALUE))
    return jnp.clip(log_value, lo_log, jnp.log(hi))


def safe_log(value: float) -> float:
    """``log(max(value, LOG_FLOOR_VALUE))`` of a Python float (initial log-space values)."""
    return math.log(max(value, LOG_FLOOR_VALUE))
