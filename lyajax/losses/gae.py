"""Generalised advantage estimation and lambda-returns for ONE trajectory (rlax style).

Written for one time axis ``[T]``; callers vmap over the env axis (``in_axes=1`` for a
``[T, N]`` rollout). Episode ends inside the trajectory are handled per step:

- ``terminated[t] = 1``: a true terminal, so ``s_{t+1}`` has value 0 (no bootstrap);
- ``truncated[t] = 1``: a time-limit cut, so the target bootstraps from the value of the
  TRUE next observation ``V(s_{t+1})`` (``next_values[t]``), which ``lyajax.rollout.env_step``
  records before it auto-resets;
- either one stops the backward accumulation: the advantage of step ``t`` does not see the
  next episode.

The estimator is Schulman et al. (2016), the one thesis Algorithm 4 (§4-2-1) names for
LPPO and eq. (4-16) for the SPPO safety advantage:
``delta_t = r_t + gamma (1 - term_t) V(s_{t+1}) - V(s_t)``,
``A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}``, ``A_T = 0``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def gae_advantages(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    truncated: jax.Array,
    gamma: jax.Array | float,
    gae_lambda: jax.Array | float,
) -> jax.Array:
    """GAE(gamma, lambda) advantages of one trajectory.

    Args:
        rewards: ``[T]`` per-step signal (reward, or a cost / safety cost for a cost critic).
        values: ``[T]`` V(s_t).
        next_values: ``[T]`` V(s_{t+1}) of the TRUE next observation (before auto-reset).
        terminated: ``[T]`` 1.0 where s_{t+1} is a true terminal (no bootstrap).
        truncated: ``[T]`` 1.0 where the episode was cut by a time limit after step t.
        gamma: discount (traced scalar allowed).
        gae_lambda: GAE lambda in [0, 1] (traced scalar allowed).

    Returns:
        ``[T]`` float32 advantages A_t.
    """
    rewards, values, next_values = (
        jnp.asarray(x, jnp.float32) for x in (rewards, values, next_values)
    )
    term = jnp.asarray(terminated, jnp.float32)
    done = jnp.maximum(term, jnp.asarray(truncated, jnp.float32))
    gamma = jnp.asarray(gamma, jnp.float32)
    gae_lambda = jnp.asarray(gae_lambda, jnp.float32)
    deltas = rewards + gamma * (1.0 - term) * next_values - values
    decay = gamma * gae_lambda * (1.0 - done)

    def body(acc, xs):
        delta, d = xs
        acc = delta + d * acc
        return acc, acc

    _, adv = jax.lax.scan(body, jnp.zeros((), jnp.float32), (deltas, decay), reverse=True)
    return adv


def lambda_returns(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    truncated: jax.Array,
    gamma: jax.Array | float,
    gae_lambda: jax.Array | float,
) -> jax.Array:
    """TD(lambda) returns ``G_t = A_t + V(s_t)`` (the value-regression target).

    With ``gae_lambda = 1`` and no bootstrapping this is the discounted return; with
    ``gae_lambda = 0`` it is the one-step target ``r_t + gamma (1 - term_t) V(s_{t+1})``
    (thesis Algorithm 4's ``R_t``). Args as :func:`gae_advantages`; returns ``[T]``.
    """
    adv = gae_advantages(rewards, values, next_values, terminated, truncated, gamma, gae_lambda)
    return adv + jnp.asarray(values, jnp.float32)


def gae_batch(rewards, values, next_values, terminated, truncated, gamma, gae_lambda):
    """:func:`gae_advantages` vmapped over the env axis of ``[T, N]`` inputs.

    Returns ``(advantages, returns)``, each ``[T, N]``.
    """
    adv = jax.vmap(gae_advantages, in_axes=(1, 1, 1, 1, 1, None, None), out_axes=1)(
        rewards, values, next_values, terminated, truncated, gamma, gae_lambda
    )
    return adv, adv + values
