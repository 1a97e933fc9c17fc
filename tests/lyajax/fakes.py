"""Fake inputs of the agent tests: an on-policy rollout, and off-policy transitions with a
safety critic known in closed form (``L(s, a) = relu(s_0)``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lyajax.types import Rollout, Transition

OBS, ACT = 3, 1  # sizes of the off-policy transitions


def fake_rollout(key, t_len=8, n=4, obs=3, act=2) -> Rollout:
    """``[t_len, n]`` random transitions (one truncation at step 3) with Gaussian-policy extras."""
    ks = jax.random.split(key, 4)
    tr = Transition(
        obs=jax.random.normal(ks[0], (t_len, n, obs)),
        action=jax.random.normal(ks[1], (t_len, n, act)),
        reward=jax.random.normal(ks[2], (t_len, n)),
        cost=jnp.zeros((t_len, n)),
        safety_cost=jnp.abs(jax.random.normal(ks[3], (t_len, n))),
        next_obs=jax.random.normal(ks[0], (t_len, n, obs)) + 0.1,
        terminated=jnp.zeros((t_len, n)),
        truncated=jnp.zeros((t_len, n)).at[3].set(1.0),
    )
    extras = {
        "log_prob": jnp.full((t_len, n), -2.0),
        "mean": jnp.zeros((t_len, n, act)),
        "log_std": jnp.zeros((t_len, n, act)),
    }
    return Rollout(tr, extras, tr.next_obs[-1], jnp.float32(0.0), jnp.float32(0.0))


def transitions(key, n, safety_cost=None, obs_low=0.1, obs_scale=1.0) -> Transition:
    """Random transitions with positive obs[0] (so relu(s_0) = s_0): ``obs`` uniform in
    ``[obs_low, 2] * obs_scale``, ``next_obs`` in ``[0.1, 2] * obs_scale``."""
    k = jax.random.split(key, 6)
    obs = jax.random.uniform(k[0], (n, OBS), minval=obs_low, maxval=2.0) * obs_scale
    nxt = jax.random.uniform(k[1], (n, OBS), minval=0.1, maxval=2.0) * obs_scale
    b = jax.random.uniform(k[2], (n,)) if safety_cost is None else jnp.full((n,), safety_cost)
    return Transition(
        obs=obs,
        action=jax.random.uniform(k[3], (n, ACT), minval=-1, maxval=1),
        reward=jax.random.normal(k[4], (n,)),
        cost=jnp.zeros((n,)),
        safety_cost=b,
        next_obs=nxt,
        terminated=(jax.random.uniform(k[5], (n,)) < 0.3).astype(jnp.float32),
        truncated=jnp.zeros((n,)),
    )


def relu_s0_critic() -> list:
    """Linear-head critic params with ``f(s, a) = relu(s_0)`` (input = concat(s, a))."""
    w1 = jnp.zeros((OBS + ACT, 1)).at[0, 0].set(1.0)
    return [{"w": w1, "b": jnp.zeros((1,))}, {"w": jnp.ones((1, 1)), "b": jnp.zeros((1,))}]
