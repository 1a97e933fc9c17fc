"""Lyapunov critic, decrease condition and Lyapunov-constrained actor losses (thesis §4).

The critic target and loss (eqs. 4-4, 4-5) of LAC, LSAC and LDDPG; the decrease condition
Delta of every Lyapunov algorithm (:func:`decrease_condition`: LAC on the main batch,
LSAC/LDDPG on the edge batch, LPPO through the importance ratio, LCPO as its constraint);
the adaptive alpha3 of LPPO and LCPO (eq. 4-13 and the code's rule); LAC's actor loss.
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


def decrease_condition(
    lyapunov_next: jax.Array,
    lyapunov: jax.Array,
    cost: jax.Array,
    alpha3: jax.Array,
    ratio: jax.Array | None = None,
    clip_eps: jax.Array | None = None,
) -> jax.Array:
    """Batch mean of the sampled Lyapunov decrease condition, the one home of Delta.

    ``Delta = mean[L(s') - sg L(s) + alpha3 c]``; ``L(s)`` (at the buffer or rollout state
    and action) never carries gradient. Two forms, by how the policy reaches ``L(s')``:

    - actor-critic (``ratio=None``; LAC eqs. 4-1/4-7, LSAC eq. 4-3, LDDPG Algorithm 1, and
      LCPO's constraint value at theta_old, where the ratio is 1): ``lyapunov_next`` is
      ``L_c(s', a~')`` with ``a~'`` a fresh action of the current actor, and the gradient
      passes through it (notes §1.2); the caller freezes the critic's parameters.
    - policy-gradient (``ratio`` given; LPPO eq. 4-12): the term is ``r(theta) sg L(s')``,
      so the gradient reaches the policy through the ratio only. With ``clip_eps`` (LPPO's
      ``clip_lyapunov_ratio``, neither the thesis nor the code clips here) it becomes the
      pessimistic ``max(r L', clip(r, 1 - eps, 1 + eps) L')`` of a term that is minimised.

    Args:
        lyapunov_next: ``[B]`` L at the next state (see the forms above).
        lyapunov: ``[B]`` L(s, a) or L(s).
        cost: ``[B]`` c(s, a), or the safety cost b (LSAC, LDDPG, LPPO, LCPO).
        alpha3: ``[]`` decrease rate (Tables 5-1 to 5-3).
        ratio: ``[B]`` importance ratio r(theta), or None.
        clip_eps: ``[]`` PPO clip range of the pessimistic form, or None.

    Returns:
        ``[]`` Delta.
    """
    sg = jax.lax.stop_gradient
    if ratio is None:
        term = lyapunov_next
    else:
        l_next = sg(lyapunov_next)
        term = ratio * l_next
        if clip_eps is not None:
            term = jnp.maximum(term, jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * l_next)
    return jnp.mean(term - sg(lyapunov) + alpha3 * cost)


#: The former name of :func:`decrease_condition` (its actor-critic form), kept for callers.
lyapunov_delta = decrease_condition


def alpha3_thesis(alpha3: jax.Array, safety_cost_seen: jax.Array, bound: jax.Array) -> jax.Array:
    """Thesis eq. (4-13): ``min(1.5 alpha3, bound)`` if the rollout saw safety cost, else
    ``min(1.01 alpha3, bound)`` (LPPO; LCPO, whose "code" trigger differs, notes §1.8).

    Args: ``alpha3`` ``[]``; ``safety_cost_seen`` ``[]`` bool; ``bound`` ``[]`` alpha3_bar.
    """
    factor = jnp.where(safety_cost_seen, 1.5, 1.01)
    return jnp.minimum(factor * alpha3, bound)


def alpha3_code(
    alpha3: jax.Array,
    running_max: jax.Array,
    episode_safety_cost: jax.Array,
    episodes_ended: jax.Array,
    bound: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """The LPPO code's alpha3 rule (notes §1.6): x1.5 when the mean safety cost of the
    episodes that ended exceeds its running maximum (which then moves up), and always
    x1.01, capped at ``bound``. Returns ``(alpha3, running_max)``, each ``[]``."""
    new_max = (episodes_ended > 0) & (episode_safety_cost > running_max)
    alpha3 = jnp.where(new_max, jnp.minimum(1.5 * alpha3, bound), alpha3)
    running_max = jnp.where(new_max, episode_safety_cost, running_max)
    return jnp.minimum(1.01 * alpha3, bound), running_max


def lac_actor_loss(
    lagrange_multiplier: jax.Array, delta: jax.Array, alpha: jax.Array, log_prob: jax.Array
) -> jax.Array:
    """Thesis eq. (4-1): ``beta E[log pi(a~|s)] + lambda Delta`` (lambda, beta held fixed).

    Args:
        lagrange_multiplier: ``[]`` lambda (gradient stopped).
        delta: ``[]`` from :func:`decrease_condition` (carries the actor gradient, eq. 4-2).
        alpha: ``[]`` temperature beta (gradient stopped).
        log_prob: ``[B]`` log pi(a~|s) of reparameterised samples at s.
    """
    lam = jax.lax.stop_gradient(lagrange_multiplier)
    return lam * delta + jax.lax.stop_gradient(alpha) * jnp.mean(log_prob)
