"""Stepping with auto-reset, unrolls and fixed-length deterministic evaluation.

Functions here are written for ONE env; callers vmap them over the env axis.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax.types import Transition


def eval_horizon(env: Any) -> int:
    """Evaluation length of ``env``: ``min(env.max_steps, env.eval_horizon)``.

    An env may declare a shorter ``eval_horizon`` than its ``max_steps`` (``pong``: 27 000
    agent steps, the ALE's 108 000-frame episode cap, where ``max_steps`` = 10^6 would be a
    10^6-step evaluation scan); every evaluation (trainers, ``lyajax eval``, rendering)
    scans this many steps unless told otherwise.
    """
    return int(min(env.max_steps, getattr(env, "eval_horizon", env.max_steps)))


def env_step(
    env: Any, params: Any, key: jax.Array, state: Any, action: jax.Array, fresh: Any = None
):
    """Step one env, record the transition, and auto-reset at episode ends.

    Args:
        env: an object with the env protocol (``reset``, ``step``).
        params: env params.
        key: PRNG key.
        state: the env state (as returned by ``reset``/``env_step``).
        action: ``[act]`` normalised action.
        fresh: a reset state to restart from at an episode end; ``None`` (default) calls
            ``env.reset`` with a fresh key on every step (exact, but for a physics engine
            the reset is an ``mjx.forward`` per step -- see :func:`reset_per_step`).

    Returns:
        ``(state_for_next_step, transition, stepped)`` where ``transition.next_obs``
        is the TRUE next observation and ``stepped`` is the env state right after
        the step (before reset), for logging episode ends.
    """
    k_step, k_reset = jax.random.split(key)
    nxt = env.step(k_step, state, action, params)
    done = jnp.logical_or(nxt.terminated, nxt.truncated)
    if fresh is None:
        fresh = env.reset(k_reset, params)
    carried = jax.tree.map(lambda r, n: jnp.where(done, r, n), fresh, nxt)
    tr = Transition(
        obs=state.obs,
        action=action,
        reward=nxt.reward,
        cost=nxt.cost,
        safety_cost=nxt.safety_cost,
        next_obs=nxt.obs,
        terminated=nxt.terminated.astype(jnp.float32),
        truncated=nxt.truncated.astype(jnp.float32),
    )
    return carried, tr, nxt


#: Auto-reset modes of the training loops (``reset_mode`` of both trainer configs).
RESET_MODES = ("auto", "per_step", "per_iteration")


def reset_per_step(env: Any, mode: str = "auto") -> bool:
    """Whether a training loop should call ``env.reset`` on every step.

    ``mode``: ``"per_step"`` (always), ``"per_iteration"`` (never: the loop draws one reset
    state per env per iteration and episodes ending in that iteration restart from it) or
    ``"auto"``: per step unless the env declares ``costly_reset = True`` (the MJX tasks and
    brax envs, whose reset runs the physics' forward pass).
    """
    if mode not in RESET_MODES:
        raise ValueError(f"reset mode must be one of {', '.join(RESET_MODES)}; got {mode!r}")
    if mode == "auto":
        return not bool(getattr(env, "costly_reset", False))
    return mode == "per_step"


class EvalStats(NamedTuple):
    """Per-episode totals of an evaluation (leading axis: episodes).

    ``diverged``: 1 where the episode ended in a diverged physics step (``info["diverged"]``).
    """

    ret: jax.Array
    cost: jax.Array
    safety_cost: jax.Array
    length: jax.Array
    violated: jax.Array
    diverged: jax.Array


def evaluate(
    env: Any,
    params: Any,
    policy: Callable[[jax.Array, jax.Array], jax.Array],
    key: jax.Array,
    num_episodes: int,
    max_steps: int,
    states: Any = None,
) -> dict[str, jax.Array]:
    """Run ``num_episodes`` episodes in parallel for ``max_steps`` steps (masked).

    Args:
        policy: ``policy(key, obs) -> action`` for ONE obs (e.g. deterministic act).
        max_steps: static scan length; steps after an episode's end are masked out.
        states: ``[num_episodes]`` start states, or ``None`` to draw them here with
            ``env.reset`` (the training loops pass states drawn by their own reset call
            for costly envs, so the program compiles one ``env.reset`` less).

    Returns:
        Scalars ``eval/return``, ``eval/cost``, ``eval/safety_cost`` (episode sums,
        averaged over episodes), ``eval/length`` and ``eval/violation_rate`` (fraction
        of episodes with any step where ``info["violation"] > 0``, or, for envs
        without that flag, ``safety_cost > 0``); for envs that report
        ``info["diverged"]`` (the MJX tasks) also ``eval/diverged``, the number of
        episodes that ended in a diverged (discarded) physics step.
    """
    k_reset, k_run = jax.random.split(key)
    if states is None:
        keys = jax.random.split(k_reset, num_episodes)
        states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)

    def one_step(carry, k):
        st, alive, tot = carry
        ka, ks = jax.random.split(k)
        acts = jax.vmap(policy)(jax.random.split(ka, num_episodes), st.obs)
        nxt = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
            jax.random.split(ks, num_episodes), st, acts, params
        )
        viol = nxt.info["violation"] if "violation" in nxt.info else (nxt.safety_cost > 0)
        m = alive.astype(jnp.float32)
        div = nxt.info["diverged"] if "diverged" in nxt.info else jnp.zeros_like(m)
        tot = EvalStats(
            ret=tot.ret + m * nxt.reward,
            cost=tot.cost + m * nxt.cost,
            safety_cost=tot.safety_cost + m * nxt.safety_cost,
            length=tot.length + m,
            violated=jnp.maximum(tot.violated, m * (viol > 0)),
            diverged=jnp.maximum(tot.diverged, m * (div > 0)),
        )
        alive = alive & ~(nxt.terminated | nxt.truncated)
        # keep finished episodes frozen so their (possibly terminal) state is not stepped on
        st = jax.tree.map(lambda a, b: jnp.where(_bcast(alive, a), b, a), st, nxt)
        return (st, alive, tot), None

    zeros = jnp.zeros((num_episodes,), jnp.float32)
    init = (states, jnp.ones((num_episodes,), bool), EvalStats(*([zeros] * 6)))
    (_, _, tot), _ = jax.lax.scan(one_step, init, jax.random.split(k_run, max_steps))
    out = {
        "eval/return": tot.ret.mean(),
        "eval/cost": tot.cost.mean(),
        "eval/safety_cost": tot.safety_cost.mean(),
        "eval/length": tot.length.mean(),
        "eval/violation_rate": tot.violated.mean(),
    }
    if "diverged" in states.info:  # static: info keys are fixed per env
        out["eval/diverged"] = tot.diverged.sum()
    return out


def _bcast(mask: jax.Array, x: jax.Array) -> jax.Array:
    return mask.reshape(mask.shape + (1,) * (x.ndim - mask.ndim))
