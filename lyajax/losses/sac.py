"""Soft actor-critic losses in the reward-maximising and the cost-minimising form.

``objective = "reward"`` (CMDP baseline, thesis §4-1-2 eqs. 4-8/4-9, notes §1.4): the
soft value is ``min_i Q_i' - alpha log pi'`` and the actor minimises
``alpha log pi - min_i Q_i``.

``objective = "cost"`` (MDP baseline "SAC_cost", notes §1.3): costs are minimised, so the
pessimistic twin is the MAX, the soft value is ``max_i Q_i' + alpha log pi'`` and the actor
minimises ``alpha log pi + max_i Q_i``. The ``+alpha log pi'`` in the target is the
mathematically consistent entropy sign for a minimised cost (an entropy bonus lowers the
cost-to-go); the original code's ``-alpha log pi'`` (notes §1.3 "Sign quirk") and its
``[B, B]`` broadcast are NOT reproduced (DESIGN.md §2).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lyajax.losses.returns import td_target

OBJECTIVES = ("cost", "reward")


def _pessimistic(q: jax.Array, objective: str) -> jax.Array:
    """min over twins for rewards, max for costs; ``q``: ``[B, num]`` -> ``[B]``."""
    return jnp.max(q, axis=-1) if objective == "cost" else jnp.min(q, axis=-1)


def soft_q_target(
    signal: jax.Array,
    terminated: jax.Array,
    next_q: jax.Array,
    next_log_prob: jax.Array,
    alpha: jax.Array,
    gamma: jax.Array,
    objective: str,
) -> jax.Array:
    """Soft Bellman target, thesis eqs. (4-8)/(4-9) (cost form: module docstring).

    Args:
        signal: ``[B]`` reward (``"reward"``) or cost (``"cost"``).
        terminated: ``[B]`` 1.0 at true terminals (truncations bootstrap).
        next_q: ``[B, num]`` target-network Q values at ``(s', a')``, a' ~ target actor.
        next_log_prob: ``[B]`` log pi'(a'|s').
        alpha: ``[]`` temperature.
        gamma: ``[]`` discount.
        objective: ``"reward"`` or ``"cost"``.

    Returns:
        ``[B]`` targets (gradient stopped).
    """
    sign = 1.0 if objective == "cost" else -1.0
    soft_v = _pessimistic(next_q, objective) + sign * alpha * next_log_prob
    return td_target(signal, terminated, soft_v, gamma)


def critic_loss(q: jax.Array, target: jax.Array) -> jax.Array:
    """Thesis eq. (4-9): ``sum_i E[1/2 (Q_i(s, a) - target)^2]``; ``q`` ``[B, num]``."""
    return jnp.sum(0.5 * jnp.mean((q - jax.lax.stop_gradient(target)[:, None]) ** 2, axis=0))


def actor_loss(log_prob: jax.Array, q: jax.Array, alpha: jax.Array, objective: str) -> jax.Array:
    """Thesis eq. (4-3) without the Lyapunov term (reward form) / notes §1.3 (cost form).

    Args:
        log_prob: ``[B]`` log pi(a~|s) of reparameterised samples.
        q: ``[B, num]`` Q(s, a~) (critic params frozen by the caller).
        alpha: ``[]`` temperature (gradient stopped here).
        objective: ``"reward"`` -> ``mean(alpha log pi - min Q)``;
            ``"cost"`` -> ``mean(alpha log pi + max Q)``.
    """
    alpha = jax.lax.stop_gradient(alpha)
    pess = _pessimistic(q, objective)
    value = pess if objective == "cost" else -pess
    return jnp.mean(alpha * log_prob + value)
