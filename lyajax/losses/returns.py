"""One-step TD targets and N-step cost sums (GAE lives in ``lyajax/losses/gae.py``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def td_target(
    signal: jax.Array, terminated: jax.Array, next_value: jax.Array, gamma: jax.Array
) -> jax.Array:
    """Bellman target ``signal + gamma (1 - terminated) stopgrad(next_value)``.

    Thesis eq. (4-5) (Lyapunov value target, ``signal = c``) and eq. (4-9) (soft Q target,
    ``next_value = V(s')`` of eq. 4-8). Only a TRUE terminal stops bootstrapping; time
    limits (``truncated``) bootstrap (the code stored them as terminal, notes §1.0 -
    not reproduced, DESIGN.md §2).

    Args:
        signal: ``[B]`` reward or cost of the transition.
        terminated: ``[B]`` float32 1.0 at true terminals.
        next_value: ``[B]`` value of the next state (from target networks).
        gamma: ``[]`` discount.

    Returns:
        ``[B]`` targets, gradient stopped.
    """
    return jax.lax.stop_gradient(signal + gamma * (1.0 - terminated) * next_value)


def horizon_sum(costs: jax.Array, dones: jax.Array, horizon: int) -> jax.Array:
    """Reference N-step cost sums along a trajectory (notes §1.2 "finite horizon").

    ``V_t = sum_{k<N} c_{t+k}``, undiscounted and without bootstrap; once an episode ends
    at step t+j (``dones[t+j] = 1``) or the array ends, later terms repeat c_{t+j} (the
    code's "edge" padding, notes §1.2/§1.12). A plain loop for tests and offline use;
    the trainer computes the same sums inside :func:`lyajax.buffers.replay_sample`.

    Args:
        costs: ``[T]`` costs of consecutive steps of one env.
        dones: ``[T]`` 1.0 where the transition ends its episode.
        horizon: static N >= 1.

    Returns:
        ``[T]`` sums.
    """
    t_len = costs.shape[0]
    idx = jnp.arange(t_len)
    total = jnp.zeros_like(costs)
    last = jnp.zeros_like(costs)
    alive = jnp.ones((t_len,), bool)
    for k in range(horizon):
        j = jnp.minimum(idx + k, t_len - 1)
        inside = alive & (idx + k < t_len)
        c = jnp.where(inside, costs[j], last)
        total, last = total + c, c
        alive = inside & (dones[j] == 0)
    return total
