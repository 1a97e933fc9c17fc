"""Beyond the visited samples: the expected residual at ANY state, its maximisation, a 2-D map.

The envs are pure JAX, so the expected residual at a state s,

    r(s) = mean_k [L(s'_k) - L(s) + alpha3 c_k],  s'_k = step(key_k, s, pi(s)),

is a differentiable function of s (the keys fix the env noise: common random numbers, so
r is a deterministic function of s during a search). :func:`ascend` maximises it by
projected signed-gradient ascent inside the box of visited states [lo, hi] (projection =
clipping to the box); the maxima are then re-evaluated with FRESH noise keys so that a
violation found by overfitting the search keys is not reported as one.

Only envs whose state IS its observation (``EnvState.sim`` has the shape of ``obs``, e.g.
CartPole) can be started at an arbitrary observation; :func:`state_at` refuses the others.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from lyajax.certify.samples import decrease_residual
from lyajax.certify.spec import LyapunovSpec


def check_searchable(env_name: str, template: Any) -> None:
    """``ValueError`` unless the env's simulator state is its observation."""
    sim, obs = template.sim, template.obs
    if not (hasattr(sim, "shape") and sim.shape == obs.shape):
        raise ValueError(
            f"{env_name}: its simulator state is not its observation, so states cannot be "
            "set from observations; run with --no-search"
        )


def state_at(template: Any, s: jax.Array) -> Any:
    """The env state with observation and simulator state ``s`` (step counter 0)."""
    return template._replace(obs=s, sim=s, t=jnp.zeros_like(template.t))


def expected_residual(
    env: Any,
    params: Any,
    act: Any,
    spec: LyapunovSpec,
    agent_state: Any,
    template: Any,
    s: jax.Array,
    keys: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """``(r(s), mean cost of the step)`` over the noise ``keys [K]`` (module docstring).

    The policy acts deterministically (its mean); the env's noise is the only randomness.
    """
    st = state_at(template, s)
    a, _ = act(keys[0], agent_state, s, True)
    l_s = spec.lyapunov(agent_state, s, a)

    def one(k):
        nxt = env.step(k, st, a, params)
        a_next, _ = act(k, agent_state, nxt.obs, True)
        return spec.lyapunov(agent_state, nxt.obs, a_next), getattr(nxt, spec.signal)

    l_next, c = jax.vmap(one)(keys)
    res = decrease_residual(
        l_next, jnp.broadcast_to(l_s, l_next.shape), c, spec.alpha3(agent_state)
    )
    return jnp.mean(res), jnp.mean(c)


def ascend(
    fn: Any, starts: jax.Array, lo: jax.Array, hi: jax.Array, steps: int, step_size: float
) -> tuple[jax.Array, jax.Array]:
    """Projected signed-gradient ascent of ``fn(s) -> []`` from each of ``starts [M, obs]``.

    Each step moves every coordinate by ``step_size * (hi - lo)`` in the direction of the
    gradient's sign and clips to [lo, hi]; non-finite gradients count as 0.

    Returns:
        ``(best states [M, obs], their fn values [M])`` over the whole path, start included.
    """
    width = hi - lo
    value_and_grad = jax.vmap(jax.value_and_grad(fn))

    def body(carry, _):
        s, best_s, best_v = carry
        v, g = value_and_grad(s)
        better = jnp.isfinite(v) & (v > best_v)
        best_s = jnp.where(better[:, None], s, best_s)
        best_v = jnp.where(better, v, best_v)
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        s = jnp.clip(s + step_size * width * jnp.sign(g), lo, hi)
        return (s, best_s, best_v), None

    init = (starts, starts, jnp.full(starts.shape[:1], -jnp.inf))
    (s, best_s, best_v), _ = jax.lax.scan(body, init, None, length=steps)
    v = jax.vmap(fn)(s)  # the last iterate too
    better = jnp.isfinite(v) & (v > best_v)
    return jnp.where(better[:, None], s, best_s), jnp.where(better, v, best_v)


def slice_grid(
    center: jax.Array, dims: tuple[int, int], lo: jax.Array, hi: jax.Array, n: int
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(xs [n], ys [n], states [n, n, obs])``: ``center`` with dims ``dims`` on an n x n grid."""
    i, j = dims
    xs = jnp.linspace(lo[i], hi[i], n)
    ys = jnp.linspace(lo[j], hi[j], n)
    gx, gy = jnp.meshgrid(xs, ys, indexing="xy")  # [n(y), n(x)]
    states = jnp.broadcast_to(center, (n, n, center.shape[0]))
    states = states.at[..., i].set(gx).at[..., j].set(gy)
    return xs, ys, states
