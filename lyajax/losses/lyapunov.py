"""Lyapunov critic and Lyapunov-constrained actor losses (thesis §4-1-1, eqs. 4-1, 4-4, 4-5).

Shared by LAC (main batch) and LSAC/LDDPG (edge batch, eq. 4-3 / Algorithm 1).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lyajax.losses.returns import td_target

LYAPUNOV_KINDS = ("value", "cost", "horizon")


def lyapunov_target(
    kind: str,
    cost: jax.Array,
    terminated: jax.Array,
    next_lyapunov: jax.Array | None,
    gamma: jax.Array,
    horizon_cost: jax.Array | None = None,
) -> jax.Array:
    """The regression target L_target(s, a) of eq. (4-4).

    - ``"value"``: eq. (4-5), ``c + gamma (1 - terminated) L'_c(s', a')`` with a' from the
      target actor and L'_c the target critic (eq. 4-5 has no terminal mask; the code's
      ``(1 - d)`` with d = true terminal is used, notes §1.2).
    - ``"cost"``: ``c(s, a)`` (thesis §4-1-1 "use cost as Lyapunov function").
    - ``"horizon"``: ``sum_{k<N} c_{t+k}`` (thesis §5-4; notes §1.2 finite horizon, last
      cost repeated past the episode end), computed by the replay buffer.

    Args:
        kind: one of ``LYAPUNOV_KINDS``.
        cost: ``[B]`` c(s, a).
        terminated: ``[B]`` 1.0 at true terminals.
        next_lyapunov: ``[B]`` L'_c(s', a') (``"value"`` only).
        gamma: ``[]`` discount.
        horizon_cost: ``[B]`` N-step sums (``"horizon"`` only).

    Returns:
        ``[B]`` targets, gradient stopped.
    """
    if kind == "value":
        return td_target(cost, terminated, next_lyapunov, gamma)
    if kind == "cost":
        return jax.lax.stop_gradient(cost)
    if kind == "horizon":
        if horizon_cost is None:
            raise ValueError(
                "lyapunov = 'horizon' needs N-step cost sums: set OffPolicyConfig.horizon to "
                "the agent's horizon (it is 0, so the batch has no horizon_cost)"
            )
        return jax.lax.stop_gradient(horizon_cost)
    raise ValueError(f"lyapunov = {kind!r}; allowed: {', '.join(LYAPUNOV_KINDS)}")


def lyapunov_critic_loss(lyapunov: jax.Array, target: jax.Array) -> jax.Array:
    """Thesis eq. (4-4): ``E[1/2 (L_c(s, a) - L_target)^2]`` (the code omits the 1/2)."""
    return 0.5 * jnp.mean((lyapunov - jax.lax.stop_gradient(target)) ** 2)


def lyapunov_delta(
    lyapunov_next: jax.Array, lyapunov: jax.Array, cost: jax.Array, alpha3: jax.Array
) -> jax.Array:
    """Batch mean of the decrease condition of eqs. (4-1)/(4-7).

    ``Delta = mean[L_c(s', f_theta(eps, s')) - L_c(s, a) + alpha3 c(s, a)]``. ``L_c(s, a)``
    uses the buffer action and carries no gradient (notes §1.2: only ``L(s', a~')`` passes
    gradient to the actor); the critic parameters are frozen by the caller.

    Args:
        lyapunov_next: ``[B]`` L_c(s', a~') with a~' a fresh sample of the current actor.
        lyapunov: ``[B]`` L_c(s, a).
        cost: ``[B]`` c(s, a) (or the safety cost b for LSAC, eq. 4-3).
        alpha3: ``[]`` decrease rate (Tables 5-2/5-3).

    Returns:
        ``[]`` Delta.
    """
    return jnp.mean(lyapunov_next - jax.lax.stop_gradient(lyapunov) + alpha3 * cost)


def lac_actor_loss(
    lagrange_multiplier: jax.Array, delta: jax.Array, alpha: jax.Array, log_prob: jax.Array
) -> jax.Array:
    """Thesis eq. (4-1): ``beta E[log pi(a~|s)] + lambda Delta`` (lambda, beta held fixed).

    Args:
        lagrange_multiplier: ``[]`` lambda (gradient stopped).
        delta: ``[]`` from :func:`lyapunov_delta` (carries the actor gradient, eq. 4-2).
        alpha: ``[]`` temperature beta (gradient stopped).
        log_prob: ``[B]`` log pi(a~|s) of reparameterised samples at s.
    """
    lam = jax.lax.stop_gradient(lagrange_multiplier)
    return lam * delta + jax.lax.stop_gradient(alpha) * jnp.mean(log_prob)
